"""Gain design and linear analysis: the coupled linearisation (python-control) against the
analytic poles of the decoupled error system and against the generated error dynamics."""
import control
import numpy as np
import pytest

import ftc_core
from codegen.robot_description import load_robot
from conftest import PLANAR2_TOML, ROOT
from ftc_core.design import (adaptive_poles, discrete_spectral_radius, gains_for_bandwidth,
                             linearize, nominal_poles)


def test_bandwidth_design_places_a_triple_pole(robot):
    params = gains_for_bandwidth(robot, 50.0, dt=1e-3)
    poles = adaptive_poles(params.k1, params.k2, params.inertia, params.lam, params.gamma_f)
    np.testing.assert_allclose(poles.real, -50.0, atol=0.2)       # a triple root: ~1e-2 spread
    assert np.all(np.abs(poles.imag) < 0.2)
    assert np.all(params.k1 > 0) and np.all(params.k2 > 0)


def test_design_rejects_a_bandwidth_the_servo_period_cannot_hold(robot):
    assert np.all(discrete_spectral_radius(gains_for_bandwidth(robot, 100.0), 1e-3) < 1)
    with pytest.raises(ValueError, match="not stable at dt"):
        gains_for_bandwidth(robot, 1500.0, dt=1e-3)


def _diagonal_mass_pose():
    """planar2 pose where M12 = m2 (lc2^2 + l1 lc2 cos q2) + I2 vanishes: M is diagonal."""
    j1, j2 = load_robot(PLANAR2_TOML).joints
    lc2 = -j2.com[0]
    c2 = -(j2.mass * lc2**2 + j2.inertia[2]) / (j2.mass * j1.a * lc2)
    return np.array([0.3, np.arccos(c2)])


def test_linearisation_equals_analytic_poles_where_m_is_diagonal(planar2):
    q = _diagonal_mass_pose()
    m = planar2.mass_matrix(q)
    assert abs(m[0, 1]) < 1e-12
    # distinct poles (a triple root is ill-conditioned: eigenvalues move by eps^(1/3))
    params = gains_for_bandwidth(planar2, [40.0, 70.0], inertia=np.diag(m), lam=2.0).with_(
        k1=[30.0, 50.0], k2=[60.0, 90.0], gamma_f=[20.0, 35.0])
    sys = linearize(planar2, params, np.concatenate([q, np.zeros(4)]))
    assert isinstance(sys, control.StateSpace) and sys.nstates == 6
    expected = np.sort_complex(adaptive_poles(params.k1, params.k2, params.inertia, params.lam,
                                              params.gamma_f).ravel())
    np.testing.assert_allclose(np.sort_complex(control.poles(sys)), expected, atol=1e-6 * 70)
    nominal = linearize(planar2, params.with_(adapt_f=False), np.concatenate([q, np.zeros(4)]))
    analytic = np.concatenate([nominal_poles(params.k1, params.k2, params.inertia, params.lam).ravel(),
                               np.zeros(2)])                     # f_hat frozen: two zero poles
    np.testing.assert_allclose(np.sort_complex(control.poles(nominal)), np.sort_complex(analytic),
                               atol=1e-6 * 70)


@pytest.mark.parametrize("name", ["ed7220c", "ur5"])      # a Lagrange model and a recursive one
def test_linearisation_equals_the_generated_error_dynamics_derivatives(name):
    """linearize's closed-form A and B (from the generated M and C) equal central finite
    differences of the generated <robot>_error_dynamics at xi = 0, f = 0, at random moving
    reference points with the adaptation on and off.  Measured worst difference 3.4e-12 of
    the largest entry (step 1e-5; rounding eps |xi_dot| / h bounds it near 1e-11), held to
    1e-10; leaving out C(q_d, qd_d), the smallest term, moves A by ~1e-4 of its largest entry."""
    robot = ftc_core.load(ROOT / "generated" / name)
    n, rng, h = robot.n, np.random.default_rng(7), 1e-5
    xi_dot = robot.functions["error_dynamics"]
    layout = robot.manifest["controller"]["params"]

    def derivatives(ref, p, of_fault: bool) -> np.ndarray:
        """Columns d xi_dot / d xi (or d f) by central differences at xi = 0, f = 0."""
        size = n if of_fault else 3 * n
        at = lambda step: np.ravel(xi_dot(*((np.zeros(3 * n), step) if of_fault else (step, np.zeros(n))), ref, p))
        return np.column_stack([(at(h * e) - at(-h * e)) / (2 * h) for e in np.eye(size)])

    for adapt in (True, False):
        # leak_f > 0 (the default is 0) so that A's -a_f leak_f entries are tested too
        params = gains_for_bandwidth(robot, 60.0, dt=1e-3).with_(adapt_f=adapt, leak_f=0.5)
        p = params.vector(layout)
        for _ in range(3):
            lo, hi = robot.limits.q_min, robot.limits.q_max
            ref = np.concatenate([rng.uniform(lo, hi), rng.uniform(-1, 1, n), rng.uniform(-2, 2, n)])
            sys = linearize(robot, params, ref)
            a, b = derivatives(ref, p, False), derivatives(ref, p, True)
            np.testing.assert_allclose(sys.A, a, rtol=0, atol=1e-10 * np.abs(a).max())
            np.testing.assert_allclose(sys.B, b, rtol=0, atol=1e-10 * np.abs(b).max())


def test_coupled_ed7220c_loop_is_stable_continuous_and_discrete(robot):
    """At a moving reference point the coupled poles stay near the design and inside the
    unit circle at 1 ms; the DC gain from an elbow fault torque to e1 is zero (adaptation)."""
    params = gains_for_bandwidth(robot, 60.0, dt=1e-3)
    ref = np.concatenate([[0.2, -0.6, 0.9, 0.3, 0.1], [0.3, -0.2, 0.4, 0.5, -0.3], np.zeros(5)])
    cont, disc = linearize(robot, params, ref, dt=1e-3)
    poles = control.poles(cont)
    assert np.all(poles.real < 0)
    # measured |s| 33-202 rad/s: the design's triple poles at 60 rad/s, moved by the coupling and
    # by M(q) at this pose against the mean J (the waist's M_11 here is below its mean, so its
    # fast pair lies near 175-202 rad/s)
    assert np.all((np.abs(poles) > 25) & (np.abs(poles) < 250))
    assert np.all(np.abs(control.poles(disc)) < 1)
    assert disc.dt == 1e-3
    np.testing.assert_allclose(control.dcgain(cont)[:, 2], 0.0, atol=1e-9)


@pytest.mark.parametrize("name, largest", [("ed7220c", 0.980), ("ur5", 0.978)])
def test_the_shipped_arms_keep_constant_gains_stable_over_their_workspace(name, largest):
    """design.coupled_spectral_radius: the sampled-data loop with the full M(q), at 256
    configurations.  The ED-7220C's and the UR5's constant gains hold it everywhere (largest
    radius measured 0.980 and 0.978: the slowest poles, on the heaviest configurations), so
    gains_for_bandwidth keeps kd_mass = gamma_mass = 0, the law of every shipped figure.
    The check can fail: 40 times the last joint's J and gamma_f (its torque gains, as if that
    joint were 40 times heavier than it is) leave the loop unstable (radius 2.9 and 3.6; at 20
    times the UR5's is 1.3, the ED-7220C's still 0.98)."""
    from ftc_core.design import coupled_spectral_radius

    robot = ftc_core.load(name)
    params = gains_for_bandwidth(robot, 60.0, dt=1e-3)
    assert params.kd_mass == 0 and params.gamma_mass == 0
    radius = coupled_spectral_radius(robot, params, 1e-3)
    assert radius.max() == pytest.approx(largest, abs=0.002)
    heavy = params.with_(inertia=params.inertia * np.where(np.arange(robot.n) == robot.n - 1, 40.0, 1.0),
                         gamma_f=params.gamma_f * np.where(np.arange(robot.n) == robot.n - 1, 40.0, 1.0))
    assert coupled_spectral_radius(robot, heavy, 1e-3).max() > 1


def test_pole_report_gives_frequency_damping_and_discrete_radius(robot):
    from ftc_core.design import pole_report

    params = gains_for_bandwidth(robot, 50.0, dt=1e-3).with_(k1=40.0)     # off the triple root
    for entry in pole_report(params, dt=1e-3):
        poles = entry["poles"]
        np.testing.assert_allclose(entry["wn_rad_s"], np.abs(poles), rtol=1e-9)
        np.testing.assert_allclose(entry["damping"], -poles.real / np.abs(poles), rtol=1e-9)
        assert np.all(entry["damping"] > 0.8)                  # well damped (k1 off the triple root)
        assert 0.9 < entry["discrete_radius"] < 1.0


def test_the_model_test_blames_at_any_disagreement_only_where_the_shift_is_exact():
    """linear_range: the span of readings on a joint whose angle moves neither M nor G (the
    first-order shift of the other observer's model is then exact in that angle), 0.25 rad
    elsewhere.  The ED-7220C's waist and wrist roll enter neither (shift error exactly 0); on the
    UR5 the pan does not and the wrist 3 barely (worst error 0.107 of thr_model over its
    travel, measured); on every other joint the error reaches 1.95-32x thr_model (measured), so
    it keeps LINEAR_RANGE."""
    from ftc_core import design

    for name, spanning in (("ed7220c", {0, 4}), ("ur5", {0, 5})):
        arm = ftc_core.load(name)
        params = design.tick_params(arm, gains_for_bandwidth(arm, 60.0, dt=1e-3))
        travel = arm.limits.q_max - arm.limits.q_min
        expected = [travel[j] + 2 * design.RANGE_MARGIN if j in spanning else design.LINEAR_RANGE for j in range(arm.n)]
        np.testing.assert_array_equal(params.linear_range, expected)
        for j in range(arm.n):
            worst = design.worst_shift_error(arm, j) / params.thr_model[j]
            if name == "ed7220c" and j in spanning:
                assert worst == 0.0, (name, j)
            elif j in spanning:
                assert worst <= design.SHIFT_ERROR_FRACTION, (name, j)
            else:
                assert worst >= 1.5, (name, j)                # measured 1.95-32


def test_the_model_test_stops_where_the_velocity_difference_moves_the_model():
    """velocity_range: the observers' velocity difference up to which taking the Coriolis and
    centrifugal torque at the feedback's velocity errs by at most half of thr_model.  The
    bound (velocity_errors) must hold for sampled velocities within qd_max, the range must end
    where the bound crosses the budget, and the wrist roll, whose velocity moves no model term
    on the ED-7220C, keeps MAX_VELOCITY_RANGE.  Measured: 3.04, 4.21, 6.03 and 16.6 rad/s on the
    others, above the 1-2 rad/s a stuck encoder's observer can lag a joint within qd_max."""
    from ftc_core import design

    arm = ftc_core.load("ed7220c")
    params = design.tick_params(arm, gains_for_bandwidth(arm, 60.0, dt=1e-3))
    ranges = params.velocity_range
    assert ranges[4] == design.MAX_VELOCITY_RANGE
    np.testing.assert_allclose(ranges[:4], [3.04, 4.21, 6.03, 16.6], rtol=0.01)
    assert np.all(ranges >= 2 * arm.limits.qd_max)
    qs = design.configurations(arm, 64)
    inv = np.linalg.inv(arm.mass_matrix(qs))
    rng = np.random.default_rng(1)
    bias = lambda v: np.einsum("kil,kl->ki", arm.coriolis_matrix(qs, v), v)
    for j in range(arm.n):
        budget = design.SHIFT_ERROR_FRACTION * params.thr_model[j]
        if j < 4:
            inside, beyond = design.velocity_errors(arm, j, [ranges[j], ranges[j] * 1.01])
            assert inside <= budget < beyond, j
        for delta in (0.5, 3.0, 20.0):
            bound = design.velocity_errors(arm, j, [delta])[0]
            for _ in range(8):
                v = rng.uniform(-1, 1, qs.shape) * arm.limits.qd_max
                shifted = v.copy()
                shifted[:, j] += delta
                error = np.abs(np.einsum("kl,kl->k", inv[:, j, :], bias(shifted) - bias(v))).max()
                assert error <= bound * (1 + 1e-9) + 1e-12, (j, delta)
                assert error >= 0.2 * bound or bound == 0, (j, delta)     # not loose: measured 0.37-0.92 of it
