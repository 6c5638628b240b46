"""The encoder/velocity noise of the simulation loops: drawn in the generated C from a seed.

The C (<robot>_normal_fill) must equal the documented algorithm (ftc_core.noise's pure-Python
copy) bit for bit, have unit variance and zero mean within sampling error, and give each
column the same noise whatever the other columns' standard deviations."""
import numpy as np
import pytest

from ftc_core.noise import STREAM_ENCODERS, check_seed, reference_normals
from ftc_core.simulate import simulate_ftc
from ftc_core.design import gains_for_bandwidth, tick_params
from ftc_core.trajectory import Hold


def test_generated_c_equals_the_documented_algorithm(robot):
    for seed, stream in ((0, 0), (1, 2), (2**64 - 1, 7)):
        c = robot.noise(seed, stream, 300, np.ones(3))
        assert np.array_equal(c.ravel(), reference_normals(seed, stream, 900))


def test_unit_variance_zero_mean_and_bounded(robot):
    z = robot.noise(11, 0, 100_000, [1.0]).ravel()
    # standard errors for 1e5 samples: mean 0.0032, variance 0.0045 (4.5 sigma bounds)
    assert abs(z.mean()) < 0.015
    assert abs(z.var() - 1.0) < 0.02
    assert np.abs(z).max() < 6.0                      # Irwin-Hall: |z| < 6 by construction
    assert 2.8 < np.mean(z**4) < 3.0                  # kurtosis 2.9 (a Gaussian's is 3)


def test_columns_and_streams_are_independent_of_each_other(robot):
    a = robot.noise(5, STREAM_ENCODERS, 50, [1e-4, 0.0, 3e-4])
    b = robot.noise(5, STREAM_ENCODERS, 50, [1e-4, 2.0, 3e-4])
    assert np.array_equal(a[:, [0, 2]], b[:, [0, 2]]) and not a[:, 1].any()
    other = robot.noise(5, STREAM_ENCODERS + 1, 50, [1e-4, 0.0, 3e-4])
    assert not np.allclose(a, other)


def test_a_seed_means_the_same_readings_in_every_run(robot):
    params = tick_params(robot, gains_for_bandwidth(robot, 60.0, dt=1e-3))
    runs = [simulate_ftc(robot, [Hold(0.1)] * robot.n, 0.05, params, noise_std=1e-4, seed=s)
            for s in (3, 3, 4)]
    assert np.array_equal(runs[0].y, runs[1].y) and not np.array_equal(runs[0].y, runs[2].y)


@pytest.mark.parametrize("seed", [-1, 2**64, 1.5, True, "1"])
def test_bad_seeds_are_refused(seed):
    with pytest.raises(ValueError, match="argument 'seed'"):
        check_seed(seed)
