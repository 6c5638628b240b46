"""Actuator fault profiles (ftc_core.faults) and analytic reference trajectories (ftc_core.trajectory)."""
from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftc_core.faults import ActuatorFault, fault_arrays, first_fault_time
from ftc_core.trajectory import Hold, Sinusoid, SmoothMove, Waypoints, reference


def switches(values: np.ndarray) -> int:
    return int(np.count_nonzero(np.diff(values != 0)))


# --- fault profiles ---------------------------------------------------------------------
def test_abrupt_step_inclusive_at_t0_and_gone_at_t_end():
    fault = ActuatorFault(joint=0, kind="abrupt", t0=1.0, magnitude=2.5, t_end=3.0)
    t = np.array([0.0, 0.999, 1.0, 2.0, 2.999, 3.0, 10.0])
    np.testing.assert_array_equal(fault.profile(t), [0, 0, 2.5, 2.5, 2.5, 0, 0])


def test_incipient_exponential_reaches_63_percent_at_time_constant():
    fault = ActuatorFault(joint=0, kind="incipient", t0=2.0, magnitude=4.0, time_constant=0.5)
    t = np.array([1.9, 2.0, 2.5, 100.0])
    value = fault.profile(t)
    assert value[0] == value[1] == 0.0
    assert value[2] == pytest.approx(4.0 * (1 - math.exp(-1)))
    assert value[2] / 4.0 == pytest.approx(0.632, abs=1e-3)
    assert value[3] == pytest.approx(4.0)


def test_incipient_ramp_is_linear_then_saturates():
    fault = ActuatorFault(joint=0, kind="incipient", t0=1.0, magnitude=-3.0,
                          growth="ramp", time_constant=2.0)
    t = np.linspace(1.0, 3.0, 41)
    value = fault.profile(t)
    np.testing.assert_allclose(value, -3.0 * (t - 1.0) / 2.0, atol=1e-12)
    np.testing.assert_allclose(np.diff(value, 2), 0.0, atol=1e-12)
    np.testing.assert_array_equal(fault.profile(np.array([0.5, 3.0, 3.5, 50.0])), [0, -3, -3, -3])


def test_intermittent_duty_fraction_over_many_periods():
    fault = ActuatorFault(joint=0, kind="intermittent", t0=0.5, magnitude=1.0, period=0.2, duty=0.3)
    t = np.linspace(0.5, 0.5 + 200 * 0.2, 400_001)[:-1]
    assert np.mean(fault.profile(t) != 0) == pytest.approx(0.3, abs=1e-3)
    assert set(np.unique(fault.profile(t))) == {0.0, 1.0}


def test_intermittent_switch_count_and_t_end():
    t = np.linspace(0.0, 10.4, 10_401)
    fault = ActuatorFault(joint=0, kind="intermittent", t0=0.5, magnitude=1.0, period=1.0, duty=0.3)
    assert switches(fault.profile(t)) == 20  # on during [0.5 + k, 0.8 + k), k = 0..9
    cut = ActuatorFault(joint=0, kind="intermittent", t0=0.5, magnitude=1.0, period=1.0, duty=0.3,
                        t_end=5.65)
    assert switches(cut.profile(t)) == 12  # k = 0..4 in full, then [5.5, 5.65)
    always = ActuatorFault(joint=0, kind="intermittent", t0=0.5, magnitude=1.0, duty=1.0)
    assert switches(always.profile(t)) == 1


def test_intermittent_explicit_intervals_honoured():
    fault = ActuatorFault(joint=0, kind="intermittent", t0=1.0, magnitude=2.0,
                          intervals=((1.0, 2.0), (3.0, 3.5), (6.0, 8.0)), period=0.1, duty=0.9)
    t = np.array([0.99, 1.0, 1.99, 2.0, 2.5, 3.2, 4.0, 7.0, 8.0, 9.0])
    np.testing.assert_array_equal(fault.profile(t), [0, 2, 2, 0, 0, 2, 0, 2, 0, 0])
    assert switches(fault.profile(np.linspace(0.0, 10.0, 10_001))) == 6


def test_loe_profile_is_a_step_of_rho():
    fault = ActuatorFault(joint=1, kind="loe", t0=1.0, magnitude=0.4)
    np.testing.assert_array_equal(fault.profile(np.array([0.5, 1.0, 5.0])), [0, 0.4, 0.4])


def test_fault_arrays_split_additive_and_loe():
    faults = [ActuatorFault(joint=0, kind="abrupt", t0=1.0, magnitude=2.0),
              ActuatorFault(joint=0, kind="abrupt", t0=2.0, magnitude=0.5),
              ActuatorFault(joint=2, kind="loe", t0=1.0, magnitude=0.3),
              ActuatorFault(joint=2, kind="loe", t0=2.0, magnitude=0.5)]
    t = np.array([0.0, 1.5, 2.5])
    additive, rho = fault_arrays(faults, t, n_joints=3)
    assert additive.shape == rho.shape == (3, 3)
    np.testing.assert_allclose(additive, [[0, 0, 0], [2, 0, 0], [2.5, 0, 0]])
    np.testing.assert_allclose(rho, [[0, 0, 0], [0, 0, 0.3], [0, 0, 1 - 0.7 * 0.5]])


def test_fault_arrays_combined_rho_stays_below_one():
    nearly = 1 - 1e-15
    faults = [ActuatorFault(joint=0, kind="loe", t0=0.0, magnitude=nearly)] * 2
    _, rho = fault_arrays(faults, np.array([1.0]), n_joints=1)
    assert 0.999 < rho[0, 0] < 1.0


def test_fault_arrays_no_faults_and_joint_out_of_range():
    additive, rho = fault_arrays([], np.linspace(0, 1, 4), n_joints=2)
    assert not additive.any() and not rho.any() and additive.shape == (4, 2)
    with pytest.raises(ValueError, match="fault joint 7: robot has 5 joints"):
        fault_arrays([ActuatorFault(joint=7, kind="abrupt", t0=0.0, magnitude=1.0)],
                     np.zeros(3), n_joints=5)


def test_first_fault_time():
    assert first_fault_time([]) == math.inf
    assert first_fault_time([ActuatorFault(joint=0, kind="abrupt", t0=3.0, magnitude=1.0),
                             ActuatorFault(joint=1, kind="loe", t0=1.5, magnitude=0.2)]) == 1.5


BASE = dict(joint=0, kind="intermittent", t0=1.0, magnitude=1.0)


@pytest.mark.parametrize("change, field", [
    (dict(joint=-1), "joint"),
    (dict(joint=1.0), "joint"),
    (dict(kind="stuck"), "kind"),
    (dict(t0=-0.1), "t0"),
    (dict(t0=math.inf), "t0"),
    (dict(t0=math.nan), "t0"),
    (dict(magnitude=math.nan), "magnitude"),
    (dict(magnitude=math.inf), "magnitude"),
    (dict(kind="loe", magnitude=1.0), "magnitude"),
    (dict(kind="loe", magnitude=-0.1), "magnitude"),
    (dict(kind="incipient", growth="cubic"), "growth"),
    (dict(kind="incipient", time_constant=0.0), "time_constant"),
    (dict(period=0.0), "period"),
    (dict(period=-1.0), "period"),
    (dict(duty=0.0), "duty"),
    (dict(duty=1.5), "duty"),
    (dict(intervals=((2.0, 1.0),), t0=2.0), "intervals"),
    (dict(intervals=((1.0, 3.0), (2.0, 4.0))), "intervals"),
    (dict(intervals=((3.0, 4.0), (1.0, 2.0)), t0=3.0), "intervals"),
    (dict(intervals=((-1.0, 1.0),), t0=0.0), "intervals"),
    (dict(kind="abrupt", intervals=((1.0, 2.0),)), "intervals"),
    (dict(intervals=((2.0, 3.0),), t0=1.0), "t0"),
    (dict(t_end=1.0), "t_end"),
    (dict(t_end=0.5), "t_end"),
])
def test_fault_validation_names_the_field(change, field):
    with pytest.raises(ValueError, match=f"fault '{field}'"):
        ActuatorFault(**{**BASE, **change})


def test_duty_message_format():
    with pytest.raises(ValueError, match=r"fault 'duty': must be in \(0, 1\], got 1.5"):
        ActuatorFault(**BASE, duty=1.5)


# --- trajectories -----------------------------------------------------------------------
H = 1e-6
TRAJECTORIES = {
    "hold": Hold(0.7),
    "smooth_move": SmoothMove(start=-0.4, target=1.2, t0=0.5, duration=1.5),
    "sinusoid": Sinusoid(offset=0.2, amplitude=0.5, frequency=0.7, phase=0.3),
    "sinusoid_ramp": Sinusoid(offset=0.2, amplitude=0.5, frequency=0.7, phase=0.3, ramp=1.5),
    "waypoints": Waypoints(times=(0.5, 1.0, 2.5, 3.0), positions=(0.0, 1.0, -0.5, -0.5)),
}
BOUNDARIES = {"smooth_move": (0.5, 2.0), "sinusoid_ramp": (0.0, 1.5),
              "waypoints": (0.5, 1.0, 2.5, 3.0)}


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_derivatives_match_central_differences(name):
    trajectory = TRAJECTORIES[name]
    t = np.linspace(-0.3, 3.5, 761)
    near = [np.abs(t - b) < 1e-3 for b in BOUNDARIES.get(name, ())]
    t = t[~np.any(near, axis=0)] if near else t
    q, qd, qdd = trajectory.evaluate(t)
    q_plus, qd_plus, _ = trajectory.evaluate(t + H)
    q_minus, qd_minus, _ = trajectory.evaluate(t - H)
    assert q.shape == qd.shape == qdd.shape == t.shape
    np.testing.assert_allclose((q_plus - q_minus) / (2 * H), qd, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose((qd_plus - qd_minus) / (2 * H), qdd, rtol=1e-5, atol=1e-6)


def test_smooth_move_endpoints_exact_and_at_rest():
    move = TRAJECTORIES["smooth_move"]
    q, qd, qdd = move.evaluate(np.array([0.0, 0.5, 2.0, 5.0]))
    np.testing.assert_array_equal(q, [-0.4, -0.4, 1.2, 1.2])
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    mid, _, _ = move.evaluate(np.array(1.25))
    assert mid == pytest.approx(0.4)


def test_sinusoid_with_ramp_starts_at_rest_at_offset():
    q, qd, qdd = TRAJECTORIES["sinusoid_ramp"].evaluate(np.array([-1.0, 0.0]))
    np.testing.assert_array_equal(q, 0.2)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    # after the ramp it is the plain sinusoid
    t = np.linspace(1.5, 4.0, 50)
    for ramped, plain in zip(TRAJECTORIES["sinusoid_ramp"].evaluate(t), TRAJECTORIES["sinusoid"].evaluate(t)):
        np.testing.assert_allclose(ramped, plain, rtol=0, atol=1e-12)


def test_waypoints_pass_through_every_point_at_rest_and_hold_outside():
    wp = TRAJECTORIES["waypoints"]
    q, qd, qdd = wp.evaluate(np.array(wp.times))
    np.testing.assert_array_equal(q, wp.positions)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    q, _, _ = wp.evaluate(np.array([-5.0, 10.0]))
    np.testing.assert_array_equal(q, [0.0, -0.5])
    # no overshoot: each segment stays between its end points
    q, _, _ = wp.evaluate(np.linspace(1.0, 2.5, 301))
    assert q.max() <= 1.0 and q.min() >= -0.5


def test_reference_shape_and_column_layout():
    joints = [TRAJECTORIES["hold"], TRAJECTORIES["smooth_move"], TRAJECTORIES["sinusoid_ramp"]]
    t = np.linspace(0.0, 3.0, 31)
    ref = reference(joints, t)
    assert ref.shape == (31, 9)
    for j, joint in enumerate(joints):
        q, qd, qdd = joint.evaluate(t)
        np.testing.assert_array_equal(ref[:, j], q)
        np.testing.assert_array_equal(ref[:, 3 + j], qd)
        np.testing.assert_array_equal(ref[:, 6 + j], qdd)


@pytest.mark.parametrize("make, cls, field", [
    (lambda: Hold(math.nan), "Hold", "value"),
    (lambda: SmoothMove(0.0, 1.0, 0.0, 0.0), "SmoothMove", "duration"),
    (lambda: SmoothMove(0.0, 1.0, 0.0, -1.0), "SmoothMove", "duration"),
    (lambda: SmoothMove(math.nan, 1.0, 0.0, 1.0), "SmoothMove", "start"),
    (lambda: SmoothMove(0.0, math.inf, 0.0, 1.0), "SmoothMove", "target"),
    (lambda: SmoothMove(0.0, 1.0, math.nan, 1.0), "SmoothMove", "t0"),
    (lambda: Sinusoid(0.0, 1.0, -1.0), "Sinusoid", "frequency"),
    (lambda: Sinusoid(0.0, math.inf, 1.0), "Sinusoid", "amplitude"),
    (lambda: Sinusoid(math.nan, 1.0, 1.0), "Sinusoid", "offset"),
    (lambda: Sinusoid(0.0, 1.0, 1.0, phase=math.inf), "Sinusoid", "phase"),
    (lambda: Sinusoid(0.0, 1.0, 1.0, ramp=-0.5), "Sinusoid", "ramp"),
    (lambda: Waypoints((0.0,), (1.0,)), "Waypoints", "times"),
    (lambda: Waypoints((0.0, 1.0, 1.0), (0.0, 1.0, 2.0)), "Waypoints", "times"),
    (lambda: Waypoints((0.0, math.inf), (0.0, 1.0)), "Waypoints", "times"),
    (lambda: Waypoints((0.0, 1.0), (0.0, 1.0, 2.0)), "Waypoints", "positions"),
    (lambda: Waypoints((0.0, 1.0), (0.0, math.nan)), "Waypoints", "positions"),
])
def test_trajectory_validation_names_the_field(make, cls, field):
    with pytest.raises(ValueError, match=f"{cls} '{field}'"):
        make()


def test_runtime_modules_do_not_import_sympy_or_casadi():
    code = ("import sys, ftc_core.faults, ftc_core.trajectory; "
            "print(sorted({'sympy', 'casadi'} & set(sys.modules)))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                            cwd=Path(__file__).resolve().parents[1])
    assert result.stdout.strip() == "[]"


def test_ramped_sinusoid_same_on_sorted_and_unsorted_times():
    """Sorted times take the fast path (the blend only up to the ramp's end); any other order
    the blend everywhere: both give the same reference."""
    wave = Sinusoid(0.2, 0.3, 0.7, phase=0.4, ramp=1.5)
    t = 1e-3 * np.arange(4001)
    order = np.random.default_rng(0).permutation(t.size)
    for fast, full in zip(wave.evaluate(t), wave.evaluate(t[order])):
        np.testing.assert_allclose(fast[order], full, rtol=0, atol=1e-15)
        assert fast.shape == t.shape
