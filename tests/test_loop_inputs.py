"""The inputs the C loops draw themselves, so that a simulation is one C call: the references
(ftc_core.trajectory's classes as records, evaluated in <robot>_closed_loop / _ftc_loop) and the
noise (drawn tick by tick from the seed).  The noise must equal <robot>_normal_fill
(ftc_core.noise) bit for bit: it is integer arithmetic.  The references must equal
trajectory.reference to the last bit or so: both do the same operations in the same order and
call libm's sin and cos (bit for bit with glibc, measured), but a numpy with its own sin (SIMD
builds) may round differently."""
import ctypes
from dataclasses import dataclass

import numpy as np
import pytest

from ftc_core import noise
from ftc_core.robot import Robot
from ftc_core.design import gains_for_bandwidth, tick_params
from ftc_core.sensor_faults import SensorFault
from ftc_core.simulate import io_struct, reference_records, simulate, simulate_ftc
from ftc_core.trajectory import Hold, Sinusoid, SmoothMove, Waypoints
from ftc_core.trajectory import reference as reference_array

DT = 1e-3
# every kind, each with a part the loop must get right: a ramp, t0 > 0, uneven waypoints
# beyond whose last time the reference holds, a phase
EVERY_KIND = [Hold(0.1), SmoothMove(-0.2, 0.3, 0.5, 2.0), Sinusoid(0.5, 0.2, 0.3, 0.1),
              Waypoints((0.5, 1.0, 3.0, 4.0), (0.0, 0.3, -0.2, 0.1)), Sinusoid(0.0, 0.3, 0.7, 1.0, ramp=0.5)]


@dataclass(frozen=True)
class Ramp:
    """A reference the C does not know: Python evaluates it."""

    slope: float

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        return self.slope * t, np.full_like(t, self.slope), np.zeros_like(t)


class CopyingView(Robot):
    """The robot, with a copy of the noise its closed loop used (q_noise, v_noise) kept after
    each call (simulate frees the arrays)."""

    def __init__(self, robot):                        # shares the loaded robot, reloads nothing
        self.__dict__.update(vars(robot))
        self.robot, self.copied = robot, {}

    def closed_loop(self, io) -> int:
        status = self.robot.closed_loop(io)
        for name in ("q_noise", "v_noise"):
            data = ctypes.cast(getattr(io, name), ctypes.POINTER(ctypes.c_double))
            self.copied[name] = np.ctypeslib.as_array(data, (io.steps, self.n)).copy()
        return status


@pytest.fixture(scope="module")
def gains(robot):
    return gains_for_bandwidth(robot, 60.0, dt=DT)


def test_the_loops_reference_equals_trajectory_reference(robot, gains):
    t = DT * np.arange(4501)
    expected = reference_array(EVERY_KIND, t)
    res = simulate(robot, EVERY_KIND, 4.5, gains)
    ftc = simulate_ftc(robot, EVERY_KIND, 4.5, tick_params(robot, gains))
    assert reference_records(robot, EVERY_KIND) is not None      # the loop evaluated them
    for got in (res.ref, ftc.ref):                               # a few units of the last bit
        np.testing.assert_allclose(got, expected, rtol=4 * np.finfo(float).eps, atol=1e-15)


def test_other_references_are_evaluated_in_python(robot, gains):
    refs = [Ramp(0.01)] + EVERY_KIND[1:]
    assert reference_records(robot, refs) is None
    res = simulate(robot, refs, 0.5, gains)
    assert np.array_equal(res.ref, reference_array(refs, DT * np.arange(501)))


def test_drawn_noise_equals_normal_fill(robot, gains):
    view = CopyingView(robot)
    simulate(view, EVERY_KIND, 0.3, gains, q_noise_std=1e-4, v_noise_std=2e-3, seed=9)
    assert np.array_equal(view.copied["q_noise"], robot.noise(9, noise.STREAM_POSITION, 300, np.full(robot.n, 1e-4)))
    assert np.array_equal(view.copied["v_noise"], robot.noise(9, noise.STREAM_VELOCITY, 300, np.full(robot.n, 2e-3)))
    ftc = simulate_ftc(robot, EVERY_KIND, 0.3, tick_params(robot, gains), noise_std=[1e-4, 3e-4], seed=2**64 - 1)
    std = np.repeat([1e-4, 3e-4], robot.n)
    assert np.array_equal(ftc.encoder_noise, robot.noise(2**64 - 1, noise.STREAM_ENCODERS, 300, std))


def test_zero_noise_is_not_drawn_and_the_seed_is_still_checked(robot, gains):
    view = CopyingView(robot)
    simulate(view, EVERY_KIND, 0.1, gains, v_noise_std=2e-3, seed=4)
    assert not view.copied["q_noise"].any() and view.copied["v_noise"].any()
    with pytest.raises(ValueError, match="argument 'seed'"):
        simulate(robot, EVERY_KIND, 0.1, gains, seed=-1)


def test_a_continued_run_equals_the_whole_run(robot, gains):
    """simulate_ftc(start=...) reads the head's reference and noise instead of drawing them."""
    params = tick_params(robot, gains)
    faults = [SensorFault(1, "primary", "offset", 0.2, 0.3)]
    kwargs = dict(q_quantum=np.radians(1 / 48), noise_std=1e-4, seed=3)
    head = simulate_ftc(robot, EVERY_KIND, 0.4, params, **kwargs)
    whole = simulate_ftc(robot, EVERY_KIND, 0.4, params, sensor_faults=faults, **kwargs)
    cont = simulate_ftc(robot, EVERY_KIND, 0.4, params, sensor_faults=faults, start=(head, 200), **kwargs)
    assert np.array_equal(cont.x, whole.x) and np.array_equal(cont.encoder_noise, whole.encoder_noise)


def test_the_manifest_names_the_streams_ftc_core_noise_uses(robot):
    assert robot.manifest["sim"]["noise_streams"] == {"position": noise.STREAM_POSITION,
                                                      "velocity": noise.STREAM_VELOCITY,
                                                      "encoders": noise.STREAM_ENCODERS}


@pytest.mark.parametrize("records", [[7.0, 0.0], [3.0, 1.0, 0.0, 0.0]], ids=["unknown kind", "one waypoint"])
def test_a_malformed_record_is_refused_by_the_loop(robot, gains, records):
    n, steps = robot.n, 3
    p = gains.vector(robot.manifest["controller"]["params"])
    spec = np.array(records + [0.0, 0.0] * (n - 1))           # the other joints: Hold(0)
    struct = io_struct(robot, "closed_loop")
    pointers = [name for name, kind in struct._fields_ if kind is ctypes.c_void_p]
    buffers = {name: np.zeros((steps + 1, 8 * n)) for name in pointers}   # wider than any row
    buffers.update(p=p, ref_spec=spec)
    optional = ("q_noise_std", "v_noise_std", "plant_scale")
    io = struct(steps=steps, dt=DT, friction=1.0, q_quantum=0.0, noise_seed=0,
                **{name: None if name in optional else buffers[name].ctypes.data for name in pointers})
    assert robot.closed_loop(io) == 3


def test_the_initial_state_starts_on_the_loops_own_reference(robot, gains):
    """x[0] (q0 omitted) is the reference at t = 0 as the loop evaluates it (its row 0, written by a
    0-tick call of the loop before the run), bit for bit, for every kind."""
    n = robot.n
    ftc = simulate_ftc(robot, EVERY_KIND, 0.05, tick_params(robot, gains))
    for res in (simulate(robot, EVERY_KIND, 0.05, gains), ftc):
        assert res.x[0, :n].tobytes() == res.ref[0, :n].tobytes()
        assert res.x[0, n:2 * n].tobytes() == res.ref[0, n:2 * n].tobytes()


def test_runs_reusing_the_sensor_scratch_equal_runs_with_fresh_arrays(robot, gains):
    """simulate_ftc makes the sensor faults' inputs in per-thread scratch arrays reused from run to
    run: a run after another with other faults equals the same run in a fresh thread (fresh
    scratch), bit for bit, and a run without sensor faults is not touched by the last one's."""
    import threading

    params = tick_params(robot, gains)
    kwargs = dict(q_quantum=np.radians(1 / 48), noise_std=1e-4, seed=3)
    first = [SensorFault(1, "primary", "offset", 0.1, 0.3), SensorFault(2, "backup", "gain", 0.1, 0.2)]
    second = [SensorFault(2, "primary", "drift", 0.2, 0.5), SensorFault(0, "backup", "stuck", 0.15)]
    runs = {}

    def run(key, faults):
        runs[key] = simulate_ftc(robot, EVERY_KIND, 0.3, params, sensor_faults=faults, **kwargs)

    run("first", first), run("second", second), run("none", [])
    for key, faults in (("second_fresh", second), ("none_fresh", [])):
        thread = threading.Thread(target=run, args=(key, faults))
        thread.start(), thread.join()
    for key in ("second", "none"):
        for name in ("x", "s", "y", "tau", "diag"):
            assert getattr(runs[key], name).tobytes() == getattr(runs[f"{key}_fresh"], name).tobytes(), (key, name)
    assert not np.array_equal(runs["first"].y, runs["second"].y)
