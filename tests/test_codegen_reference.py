"""The compiled C equals the SymPy Lagrangian reference at random states (1e-10 relative)."""
import numpy as np
import pytest

from conftest import random_states
from lugre_reference import lugre, params

COUNT = 120


def assert_close(actual, expected, rtol=1e-10):
    scale = max(np.max(np.abs(expected)), 1e-300)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


@pytest.fixture(scope="module")
def states(robot):
    return random_states(robot, COUNT, seed=7)


def test_mass_coriolis_gravity_match_sympy(robot, reference, states):
    q, qd, _ = states
    for k in range(COUNT):
        assert_close(robot.mass_matrix(q[k]), reference.mass_matrix(q[k]))
        assert_close(robot.coriolis_matrix(q[k], qd[k]), reference.coriolis_matrix(q[k], qd[k]))
        assert_close(robot.gravity(q[k]), reference.gravity(q[k]))
        assert_close(robot.energy(q[k], qd[k])[1], reference.potential(q[k]))


def test_friction_matches_independent_lugre(robot, states):
    _, qd, z = states
    p = params(robot)
    for k in range(COUNT):
        zdot, force = robot.friction(qd[k], z[k])
        ref_zdot, ref_force = lugre(p, qd[k], z[k])
        assert_close(zdot, ref_zdot)
        assert_close(force, ref_force)


def test_forward_dynamics_matches_lagrangian_solve(robot, reference, states):
    q, qd, z = states
    rng = np.random.default_rng(3)
    tau = rng.uniform(-1, 1, (COUNT, robot.n)) * robot.limits.tau_max
    p = params(robot)
    for k in range(COUNT):
        _, force = lugre(p, qd[k], z[k])
        rhs = tau[k] - reference.coriolis_matrix(q[k], qd[k]) @ qd[k] - reference.gravity(q[k]) - force
        expected = np.linalg.solve(reference.mass_matrix(q[k]), rhs)
        assert_close(robot.forward_dynamics(q[k], qd[k], tau[k], z[k]), expected)
        frictionless = np.linalg.solve(reference.mass_matrix(q[k]), rhs + force)
        assert_close(robot.forward_dynamics(q[k], qd[k], tau[k], z[k], friction=False), frictionless)


def test_batch_forms_equal_single_calls(robot, states):
    q, qd, z = states
    tau = np.ones((COUNT, robot.n))
    batch_m = robot.mass_matrix(q)
    batch_fd = robot.forward_dynamics(q, qd, tau, z)
    assert batch_m.shape == (COUNT, robot.n, robot.n)
    for k in (0, 17, COUNT - 1):
        np.testing.assert_array_equal(batch_m[k], robot.mass_matrix(q[k]))
        np.testing.assert_array_equal(batch_fd[k], robot.forward_dynamics(q[k], qd[k], tau[k], z[k]))
