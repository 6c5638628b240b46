"""The plant with model error: per-link mass, inertia and friction factors give the plant of
the robot file with those parameters scaled, and factors of 1 give plant_step."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from codegen.export import to_casadi
from codegen.lagrange import derive_lagrange
from codegen.plant import plant_step
from codegen.robot_description import load_robot
from codegen.uncertain_plant import _with_link, uncertain_plant_step

from conftest import PLANAR2_TOML


def _scaled_robot(robot, mass, inertia, friction):
    """The robot file with link i's mass, inertia tensor and all five LuGre parameters scaled."""
    for i, joint in enumerate(robot.joints):
        f, k = joint.friction, friction[i]
        lugre = dataclasses.replace(f, sigma0=f.sigma0 * k, sigma1=f.sigma1 * k, sigma2=f.sigma2 * k,
                                    fc=f.fc * k, fs=f.fs * k)
        robot = _with_link(robot, i, mass=joint.mass * mass[i], inertia=tuple(v * inertia[i] for v in joint.inertia),
                           friction=lugre)
    return robot


@pytest.fixture(scope="module")
def planar2_steps():
    robot = load_robot(PLANAR2_TOML)
    model = derive_lagrange(robot)
    return robot, to_casadi(uncertain_plant_step(model, 1), "p2"), to_casadi(plant_step(model, 1), "p2")


def test_factors_are_the_robot_file_with_scaled_parameters(planar2_steps):
    robot, uncertain, nominal = planar2_steps
    rng = np.random.default_rng(4)
    n = robot.n
    for _ in range(3):
        mass, inertia, friction = (rng.uniform(0.6, 1.4, n) for _ in range(3))
        reference = to_casadi(plant_step(derive_lagrange(_scaled_robot(robot, mass, inertia, friction)), 1), "p2")
        for _ in range(5):
            x = np.concatenate([rng.uniform(-2, 2, n), rng.uniform(-3, 3, n), rng.uniform(-1e-3, 1e-3, n)])
            tau = rng.uniform(-5, 5, n)
            scale = np.concatenate([mass, inertia, friction])
            got = np.array(uncertain(x, tau, 1e-3, 1.0, scale)).ravel()
            want = np.array(reference(x, tau, 1e-3, 1.0)).ravel()
            assert np.allclose(got, want, rtol=1e-12, atol=1e-14)
            # and the factors matter: the nominal plant is measurably elsewhere
            assert np.abs(got - np.array(nominal(x, tau, 1e-3, 1.0)).ravel()).max() > 1e-6


def test_unit_factors_are_plant_step_in_the_generated_c(robot):
    rng = np.random.default_rng(5)
    n = robot.n
    x = np.hstack([rng.uniform(-1, 1, (50, n)), rng.uniform(-1, 1, (50, n)), rng.uniform(-1e-3, 1e-3, (50, n))])
    tau = rng.uniform(-5, 5, (50, n))
    ones = np.ones((50, 3 * n))
    uncertain = robot.functions["uncertain_plant_step"]
    nominal = robot.functions["plant_step"]
    # the same model written as a sum over links: equal to rounding
    assert np.allclose(uncertain(x, tau, 1e-3, 1.0, ones), nominal(x, tau, 1e-3, 1.0), rtol=1e-12, atol=1e-15)
    heavier = ones.copy()
    heavier[:, 1] = 1.2                     # the shoulder link 20 % heavier: more gravity torque
    assert not np.allclose(uncertain(x, tau, 1e-3, 1.0, heavier), nominal(x, tau, 1e-3, 1.0), rtol=0, atol=1e-9)


def _loop_case(robot):
    from ftc_core.design import gains_for_bandwidth, tick_params
    from ftc_core.trajectory import Sinusoid

    gains = gains_for_bandwidth(robot, np.full(robot.n, 60.0), dt=1e-3)
    refs = [Sinusoid(0.2 * i - 0.4, 0.2, 0.5, 0.3 * i, 0.5) for i in range(robot.n)]
    return gains, tick_params(robot, gains), refs


def test_both_loops_run_the_plant_with_model_error(robot):
    from ftc_core.simulate import simulate, simulate_ftc

    gains, tick, refs = _loop_case(robot)
    n = robot.n
    ones = np.ones(3 * n)
    heavier = ones.copy()
    heavier[1] = 1.3                              # the shoulder link 30 % heavier than the model
    for run in (lambda scale: simulate(robot, refs, 2.0, gains, plant_scale=scale),
                lambda scale: simulate_ftc(robot, refs, 2.0, tick, plant_scale=scale)):
        nominal, unit, heavy = run(None), run(ones), run(heavier)
        # no noise, no quantisation: unit factors follow the model's plant to rounding
        assert np.allclose(unit.x, nominal.x, rtol=0, atol=1e-9)
        # the heavier shoulder link needs more torque, which f_hat supplies (the law's model is
        # unchanged; f_hat enters tau with a minus sign): -0.245 N m measured over the last 0.5 s
        extra = (heavy.f_hat[-500:, 1] - nominal.f_hat[-500:, 1]).mean()
        assert -0.3 < extra < -0.2, extra
    with pytest.raises(ValueError, match="plant_scale"):
        simulate_ftc(robot, refs, 0.1, tick, plant_scale=np.zeros(3 * n))
