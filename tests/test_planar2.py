"""A 2-DoF planar arm in the same TOML format, generated on the fly, equals the
textbook closed form (Spong, Hutchinson, Vidyasagar, Robot Modeling and Control, 7.4)."""
import numpy as np

from codegen.robot_description import load_robot
from conftest import PLANAR2_TOML


def textbook(desc, q, qd):
    j1, j2 = desc.joints
    l1, lc1, lc2 = j1.a, -j1.com[0], -j2.com[0]
    m1, m2, i1, i2 = j1.mass, j2.mass, j1.inertia[2], j2.inertia[2]
    g = -desc.gravity[1]
    c2 = np.cos(q[1])
    m = np.array([[m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + i1 + i2,
                   m2 * (lc2**2 + l1 * lc2 * c2) + i2],
                  [m2 * (lc2**2 + l1 * lc2 * c2) + i2, m2 * lc2**2 + i2]])
    h = -m2 * l1 * lc2 * np.sin(q[1])
    c = np.array([[h * qd[1], h * (qd[0] + qd[1])], [-h * qd[0], 0.0]])
    grav = np.array([(m1 * lc1 + m2 * l1) * g * np.cos(q[0]) + m2 * lc2 * g * np.cos(q[0] + q[1]),
                     m2 * lc2 * g * np.cos(q[0] + q[1])])
    return m, c, grav


def test_planar2_matches_textbook_closed_form(planar2):
    desc = load_robot(PLANAR2_TOML)
    assert planar2.n == 2 and planar2.joint_names == ("j1", "j2")
    rng = np.random.default_rng(5)
    for _ in range(100):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        m, c, g = textbook(desc, q, qd)
        np.testing.assert_allclose(planar2.mass_matrix(q), m, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(planar2.coriolis_matrix(q, qd), c, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(planar2.gravity(q), g, rtol=1e-12, atol=1e-13)


def test_planar2_forward_dynamics_inverts_textbook_model(planar2):
    desc = load_robot(PLANAR2_TOML)
    q, qd, tau = np.array([0.4, -1.1]), np.array([0.7, -0.3]), np.array([3.0, -1.0])
    m, c, g = textbook(desc, q, qd)
    qdd = planar2.forward_dynamics(q, qd, tau, np.zeros(2), friction=False)
    np.testing.assert_allclose(m @ qdd + c @ qd + g, tau, rtol=1e-12)
