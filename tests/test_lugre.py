"""LuGre friction as generated: steady state and pre-sliding hysteresis."""
import numpy as np

from lugre_reference import params, stribeck


def settle_bristles(robot, v, seconds=2.0, h=1e-4):
    """Integrate z' (from the generated friction function) at constant velocities v (k, n)."""
    z = np.zeros_like(v)
    for _ in range(int(seconds / h)):
        zdot, force = robot.friction(v, z)
        z = z + h * zdot
    return robot.friction(v, z)


def test_steady_state_force_is_stribeck_curve_plus_viscous(robot):
    p = params(robot)
    speeds = np.array([-0.8, -0.2, -0.05, -0.01, 0.01, 0.03, 0.05, 0.1, 0.5, 1.0])
    v = np.tile(speeds[:, None], (1, robot.n))
    zdot, force = settle_bristles(robot, v)
    assert np.max(np.abs(zdot)) < 1e-9
    expected = stribeck(p, v) * np.sign(v) + p["sigma2"] * v
    np.testing.assert_allclose(force, expected, rtol=1e-7)
    # the Stribeck dip: friction falls from ~Fs near zero speed before viscous friction takes over
    slow, mid = force[speeds == 0.01][0], force[speeds == 0.1][0]
    assert np.all(slow > mid)
    assert np.all(slow < p["fs"] + p["sigma2"] * 0.01 + 1e-9)


def test_steady_friction_is_the_settled_friction_force(robot):
    """The generated steady_friction (the model's fixed point, what the campaign's isolability
    analysis counts on) equals the friction force once the states have settled."""
    speeds = np.array([-0.8, -0.05, -0.01, 0.01, 0.05, 1.0])
    v = np.tile(speeds[:, None], (1, robot.n))
    zdot, force = settle_bristles(robot, v)
    assert np.max(np.abs(zdot)) < 1e-9
    np.testing.assert_allclose(robot.steady_friction(v), force, rtol=1e-7)   # the settling residual
    assert np.all(robot.steady_friction(np.zeros(robot.n)) == 0)


def test_presliding_displacement_shows_hysteresis_bounded_by_fs(robot):
    """x(t) = A sin(2 pi t), A half the Coulomb deflection: a spring-like loop with area, |F| <= Fs."""
    p = params(robot)
    amplitude = 0.5 * p["fc"] / p["sigma0"]
    h, period = 1e-5, 1.0
    t = np.arange(0.0, 2 * period, h)
    x = amplitude * np.sin(2 * np.pi * t / period)[:, None]
    v = amplitude * 2 * np.pi / period * np.cos(2 * np.pi * t / period)[:, None] * np.ones(robot.n)
    z = np.zeros(robot.n)
    forces = np.empty((t.size, robot.n))
    for k in range(t.size):
        zdot, forces[k] = robot.friction(v[k], z)
        z = z + h * zdot
    last = t >= period                                   # second cycle: periodic regime
    f, xs = forces[last], x[last] * np.ones(robot.n)
    assert np.all(np.abs(forces) <= p["fs"])
    loop_area = -np.sum(f * np.gradient(xs, axis=0), axis=0)   # work done by friction per cycle
    assert np.all(loop_area < 0) or np.all(loop_area > 0)
    dissipated = np.abs(loop_area)
    viscous_only = np.pi * amplitude**2 * 2 * np.pi / period * (p["sigma1"] + p["sigma2"])
    assert np.all(dissipated > 2 * viscous_only)         # hysteresis, not just damping
    # pre-sliding is stiff: force tracks sigma0 x to within the hysteresis
    stiffness = np.polyfit(xs[:, 0], f[:, 0], 1)[0]
    assert 0.5 * p["sigma0"][0] < stiffness < 1.1 * p["sigma0"][0]
