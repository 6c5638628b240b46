"""Physical identities of the generated model, and its kinematics against an
independent numpy implementation of standard DH."""
import numpy as np
import pytest

from codegen.robot_description import load_robot
from conftest import ED7220C_TOML, random_states


def dh_mass_matrix(desc, q):
    """M from standard DH in plain numpy: sum m Jv^T Jv + Jw^T R I R^T Jw + diag(armature)."""
    n = desc.n
    rot, org = np.eye(3), np.zeros(3)
    axes, origins, m = [], [], np.diag([j.armature for j in desc.joints])
    for i, j in enumerate(desc.joints):
        axes.append(rot[:, 2].copy())
        origins.append(org.copy())
        th, al = q[i] + np.radians(j.theta_offset_deg), np.radians(j.alpha_deg)
        a = np.array([[np.cos(th), -np.sin(th) * np.cos(al), np.sin(th) * np.sin(al)],
                      [np.sin(th), np.cos(th) * np.cos(al), -np.cos(th) * np.sin(al)],
                      [0, np.sin(al), np.cos(al)]])
        org = org + rot @ np.array([j.a * np.cos(th), j.a * np.sin(th), j.d])
        rot = rot @ a
        com = org + rot @ np.array(j.com)
        jv, jw = np.zeros((3, n)), np.zeros((3, n))
        for k in range(i + 1):
            jv[:, k] = np.cross(axes[k], com - origins[k])
            jw[:, k] = axes[k]
        ixx, iyy, izz, ixy, ixz, iyz = j.inertia
        inertia = rot @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ rot.T
        m = m + j.mass * jv.T @ jv + jw.T @ inertia @ jw
    return m


@pytest.fixture(scope="module")
def states(robot):
    return random_states(robot, 200, seed=11)


def test_mass_matrix_equals_independent_dh_implementation(robot, states):
    desc = load_robot(ED7220C_TOML)
    for q in states[0][:50]:
        np.testing.assert_allclose(robot.mass_matrix(q), dh_mass_matrix(desc, q), rtol=1e-12, atol=1e-14)


def test_mass_matrix_symmetric_positive_definite(robot, states):
    m = robot.mass_matrix(states[0])
    np.testing.assert_array_equal(m, np.swapaxes(m, 1, 2))
    assert np.linalg.eigvalsh(m).min() > 1e-3      # armature alone is >= 5e-3 on every joint


def test_mdot_minus_2c_is_skew_symmetric(robot, states):
    q, qd, _ = states
    eps = 1e-6
    for k in range(50):
        mdot = (robot.mass_matrix(q[k] + eps * qd[k]) - robot.mass_matrix(q[k] - eps * qd[k])) / (2 * eps)
        n_mat = mdot - 2 * robot.coriolis_matrix(q[k], qd[k])
        assert np.max(np.abs(n_mat + n_mat.T)) < 1e-8 * max(1.0, np.max(np.abs(mdot)))
        # and it is not trivially so: C is far from symmetric-part-only
        assert np.max(np.abs(n_mat)) > 1e-4 * np.max(np.abs(mdot))


def test_rigid_body_torque_inverts_the_frictionless_forward_dynamics(robot, states):
    """Robot.rigid_body_torque(q, qd, qdd) gives back the torque that forward_dynamics without
    friction turned into qdd, for k points in one call and for one point."""
    q, qd, z = states
    tau = np.random.default_rng(3).uniform(-10.0, 10.0, q.shape)
    qdd = robot.forward_dynamics(q, qd, tau, z, friction=False)
    np.testing.assert_allclose(robot.rigid_body_torque(q, qd, qdd), tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(robot.rigid_body_torque(q[0], qd[0], qdd[0]), tau[0], rtol=1e-9, atol=1e-9)


def test_gravity_is_gradient_of_potential(robot, states):
    eps = 1e-6
    for q in states[0][:50]:
        grad = [(robot.energy(q + eps * e, 0 * q)[1] - robot.energy(q - eps * e, 0 * q)[1]) / (2 * eps)
                for e in np.eye(robot.n)]
        np.testing.assert_allclose(robot.gravity(q), grad, rtol=1e-7, atol=1e-8)


def _energy(robot, traj, with_bristle):
    e = np.array([robot.energy(x[:robot.n], x[robot.n:2 * robot.n], x[2 * robot.n:]) for x in traj])
    return e.sum(axis=1) if with_bristle else e[:, :2].sum(axis=1)


Q0 = np.array([0.3, -0.8, 1.0, 0.5, 0.2])


def test_frictionless_free_motion_conserves_energy_to_second_order(robot):
    """Energy drift of the plant step, tau = 0, no friction: bounded, and 4x smaller at dt/2."""
    drift = {}
    for dt in (1e-3, 5e-4):
        steps = int(round(2.0 / dt))
        traj = robot.rollout(robot.state(Q0), np.zeros((steps, robot.n)), dt, friction=False)
        e = _energy(robot, traj[::10], with_bristle=False)
        assert np.ptp(traj[:, :robot.n]) > 1.0          # the arm really swings
        drift[dt] = np.max(np.abs(e - e[0])) / np.max(np.abs(e))
    assert drift[1e-3] < 1e-4
    assert 3.0 < drift[1e-3] / drift[5e-4] < 5.0      # second-order integrator


def test_friction_never_increases_stored_energy(robot):
    """T + P + sum 1/2 sigma0 z^2 is non-increasing step by step under LuGre friction, tau = 0."""
    traj = robot.rollout(robot.state(Q0), np.zeros((3000, robot.n)), 1e-3, friction=True)
    e = _energy(robot, traj, with_bristle=True)
    assert np.max(np.diff(e)) <= 1e-12 * np.max(np.abs(e))
    assert e[0] - e[-1] > 1.0                          # and it dissipates (J)
