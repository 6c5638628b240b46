"""Adaptive backstepping on the ED-7220C: the issue's acceptance scenarios (1 kHz, friction on).

Sensing in every scenario: the encoder quantised at 48 counts per degree (the ED-7220C's
~6500 counts over 270 degrees), the velocity input with 2 mrad/s white noise.  Gains from
design.gains_for_bandwidth: 60 rad/s (three poles of each joint's adaptive error loop)
unless a test says otherwise.
"""
import numpy as np
import pytest

from codegen.lagrange import derive_lagrange
from codegen.robot_description import load_robot
from conftest import PLANAR2_TOML
from ftc_core.design import gains_for_bandwidth
from ftc_core.faults import ActuatorFault
from ftc_core.simulate import simulate
from ftc_core.trajectory import Sinusoid

SENSING = dict(q_quantum=np.radians(1 / 48), v_noise_std=0.002, seed=1)
MOTION = [Sinusoid(0.0, 0.3, 0.2, ramp=1.0), Sinusoid(-0.5, 0.25, 0.25, ramp=1.0),
          Sinusoid(0.8, 0.3, 0.3, ramp=1.0), Sinusoid(0.3, 0.3, 0.35, ramp=1.0),
          Sinusoid(0.0, 0.5, 0.4, ramp=1.0)]
SHOULDER, ELBOW = 1, 2


@pytest.fixture(scope="module")
def gains(robot):
    return gains_for_bandwidth(robot, 60.0, dt=1e-3)


@pytest.fixture(scope="module")
def fault_free(robot, gains):
    return simulate(robot, MOTION, 10.0, gains, **SENSING)


def test_fault_free_tracking_of_a_multi_joint_trajectory(fault_free):
    assert np.all(fault_free.rms_error(1.0) <= 1e-3)          # issue: <= 1 mrad per joint after 1 s
    assert np.all(fault_free.rms_error(1.0) <= 2e-4)          # measured ~3e-5: a tighter guard
    assert np.ptp(fault_free.q_d, axis=0).min() > 0.4          # and the joints really move
    assert not fault_free.saturated.any()


def test_friction_compensation_in_the_stick_slip_regime(robot, gains):
    """Slow 0.1 Hz, 0.05 rad sinusoids (|v| <= 0.03 rad/s, below the Stribeck velocity);
    nominal controller (no fault adaptation, which would otherwise absorb friction)."""
    slow = [Sinusoid(m.offset, 0.05, 0.1) for m in MOTION]
    nominal = gains.with_(adapt_f=False)
    on = simulate(robot, slow, 20.0, nominal, **SENSING).rms_error(1.0)
    off = simulate(robot, slow, 20.0, nominal.with_(friction_comp=False), **SENSING).rms_error(1.0)
    assert np.all(off >= 3 * on)                                # issue: at least 3x; measured 18-28x


def _settling_time(result, joint, value, t_fault, band=0.05):
    """Time after t_fault from which f_hat stays within band * value."""
    outside = np.abs(result.f_hat[:, joint] - value) > band * abs(value)
    late = np.where(outside & (result.t >= t_fault))[0]
    return 0.0 if late.size == 0 else result.t[late[-1] + 1] - t_fault


def test_abrupt_elbow_fault_is_estimated_and_cancelled(robot):
    """30 % of tau_max (6 N m) on the elbow at 8 s.  Meeting '<= 2x the fault-free RMS over
    8-10 s' takes an elbow bandwidth of 170 rad/s here (at 60 rad/s the ratio is ~50x:
    the fault-free error under this sensing is only ~3e-5 rad, so any transient dominates)."""
    params = gains_for_bandwidth(robot, [60, 60, 170, 60, 60], dt=1e-3)
    fault = ActuatorFault(ELBOW, "abrupt", 8.0, 0.3 * robot.limits.tau_max[ELBOW])
    free = simulate(robot, MOTION, 10.0, params, **SENSING)
    ftc = simulate(robot, MOTION, 10.0, params, faults=[fault], **SENSING)
    nominal = simulate(robot, MOTION, 10.0, params.with_(adapt_f=False), faults=[fault], **SENSING)
    assert _settling_time(ftc, ELBOW, fault.magnitude, 8.0) <= 1.0          # measured 0.03 s
    rms_free, rms_ftc, rms_nom = (r.rms_error(8.0, 10.0)[ELBOW] for r in (free, ftc, nominal))
    assert rms_ftc <= 2.0 * rms_free                                          # measured 1.8x
    assert rms_nom >= 5.0 * rms_ftc                                           # measured 17x


def test_intermittent_shoulder_fault_from_3s(robot, gains):
    """12 N m (30 % of 40) on the shoulder, on for 1 s of every 2 s from 3 s."""
    fault = ActuatorFault(SHOULDER, "intermittent", 3.0, 12.0, period=2.0, duty=0.5)
    ftc = simulate(robot, MOTION, 10.0, gains, faults=[fault], **SENSING)
    nominal = simulate(robot, MOTION, 10.0, gains.with_(adapt_f=False), faults=[fault], **SENSING)
    assert ftc.rms_error(3.0, 10.0)[SHOULDER] * 5 <= nominal.rms_error(3.0, 10.0)[SHOULDER]  # ~6.5x
    assert np.abs(ftc.error[ftc.t >= 3.0, SHOULDER]).max() < 5e-3
    on = (ftc.t >= 9.5) & (ftc.t < 10.0)                           # late in an 'on' phase
    assert np.all(np.abs(ftc.f_hat[on, SHOULDER] - 12.0) < 0.6)


@pytest.mark.parametrize("fault", [
    ActuatorFault(SHOULDER, "incipient", 3.0, 12.0, time_constant=1.0),
    ActuatorFault(ELBOW, "incipient", 3.0, 6.0, growth="ramp", time_constant=2.0),
], ids=["shoulder-exponential", "elbow-ramp"])
def test_incipient_faults(robot, gains, fault):
    ftc = simulate(robot, MOTION, 10.0, gains, faults=[fault], **SENSING)
    nominal = simulate(robot, MOTION, 10.0, gains.with_(adapt_f=False), faults=[fault], **SENSING)
    j = fault.joint
    assert ftc.rms_error(3.0, 10.0)[j] * 20 <= nominal.rms_error(3.0, 10.0)[j]   # ~80x
    assert np.abs(ftc.error[ftc.t >= 3.0, j]).max() < 1e-3
    assert abs(ftc.f_hat[-1, j] - fault.magnitude) < 0.05 * fault.magnitude


def test_loss_of_effectiveness_is_estimated(robot, gains):
    """The shoulder keeps 60 % of its torque from 3 s; rho adaptation alone (with additive
    adaptation on as well the two explain the same data and rho_hat drifts to its bound)."""
    fault = ActuatorFault(SHOULDER, "loe", 3.0, 0.4)
    ftc = simulate(robot, MOTION, 10.0, gains.with_(adapt_f=False, adapt_rho=True, gamma_rho=10.0),
                   faults=[fault], **SENSING)
    nominal = simulate(robot, MOTION, 10.0, gains.with_(adapt_f=False), faults=[fault], **SENSING)
    assert abs(ftc.rho_hat[-1, SHOULDER] - 0.4) < 0.03
    assert ftc.rms_error(6.0, 10.0)[SHOULDER] * 5 <= nominal.rms_error(6.0, 10.0)[SHOULDER]


def test_fault_beyond_the_torque_margin_is_flagged_and_stays_finite(robot, gains):
    fault = ActuatorFault(ELBOW, "abrupt", 5.0, 1.5 * robot.limits.tau_max[ELBOW])
    res = simulate(robot, MOTION, 10.0, gains, faults=[fault], **SENSING)
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.tau))
    assert np.all(np.abs(res.tau) <= robot.limits.tau_max + 1e-12)
    assert not res.tolerable()[ELBOW]
    ok = simulate(robot, MOTION, 10.0, gains, faults=[ActuatorFault(ELBOW, "abrupt", 5.0, 6.0)], **SENSING)
    assert ok.tolerable().all()
    assert np.all(np.abs(ok.f_hat) <= gains.f_max + 1e-12)


def _lyapunov(robot, res, params, fault_torque):
    n = robot.n
    e1 = res.error
    e2 = res.qd - (res.ref[:, n:2 * n] - params.k1 * e1)
    m = robot.mass_matrix(res.q)
    f_err = fault_torque - res.f_hat
    v = 0.5 * np.sum(params.lam * e1**2, 1) + 0.5 * np.einsum("ki,kij,kj->k", e2, m, e2) \
        + 0.5 * np.sum(f_err**2 / params.gamma_f, 1)
    claimed = -np.sum(params.lam * params.k1 * e1**2 + params.inertia * params.k2 * e2**2, 1)
    return v, claimed


@pytest.mark.parametrize("fault", [None, ActuatorFault(ELBOW, "abrupt", 0.0, 3.0)], ids=["free", "constant"])
def test_lyapunov_function_decreases_along_simulated_trajectories(robot, fault):
    """Exact sensing, initial error of 0.05 rad per joint: V falls at the rate the proof
    claims (within the ZOH discretisation) until it reaches the numerical floor."""
    params = gains_for_bandwidth(robot, 30.0, dt=1e-3)
    q0 = np.array([m.offset for m in MOTION]) + 0.05
    res = simulate(robot, MOTION, 2.0, params, faults=[] if fault is None else [fault], q0=q0)
    f_true = np.zeros(robot.n) if fault is None else np.eye(robot.n)[fault.joint] * fault.magnitude
    v, claimed = _lyapunov(robot, res, params, f_true)
    above_floor = v[:-1] > 1e-4 * v[0]
    rate = np.diff(v) / res.dt
    assert above_floor.sum() > 100
    assert np.all(rate[above_floor] < 0)
    assert np.all(rate[above_floor] <= 0.5 * claimed[:-1][above_floor])     # >= half the claimed decrease
    assert v[-1] < 1e-5 * v[0]


def test_generation_time_proof_rejects_a_wrong_law(monkeypatch):
    """Swap C alpha1 for C q' in the law: the proof must fail (it is not a rubber stamp)."""
    import codegen.lyapunov as lyapunov
    from codegen import control_laws

    model = derive_lagrange(load_robot(PLANAR2_TOML))
    assert lyapunov.prove(model)["Vdot"].startswith("-e1'")

    def wrong(m, coriolis, grav, friction_hat, f_hat, e1, e2, alpha1, alpha1_dot, g):
        return control_laws.backstepping_torque(m, coriolis, grav, friction_hat, f_hat, e1, e2,
                                                alpha1 + e2, alpha1_dot, g)
    monkeypatch.setattr(lyapunov, "backstepping_torque", wrong)
    with pytest.raises(lyapunov.ProofError):
        lyapunov.prove(model)
