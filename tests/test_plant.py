"""The discrete plant step against a tight-tolerance integration of the continuous model.

Reference: scipy DOP853 (rtol 1e-10, atol 1e-12) of x' = [qd, forward_dynamics, z'] built
from the generated continuous functions (themselves checked against SymPy), with the
same zero-order-hold torque, period by period.  Measured at 1 ms over 0.5 s
(stick-slip: |qd| < 1.4 rad/s with reversals; moving: up to 4.6 rad/s, where the
bristle rate sigma0 |v| / g reaches ~7000 1/s and explicit RK4 at 1 ms would diverge):
max position error 9e-6 and 2.3e-4 rad, below one encoder count (3.6e-4 rad).
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

Q0 = np.array([0.3, -0.8, 1.0, 0.5, 0.2])
CASES = {  # torque amplitude on top of gravity compensation at Q0, N m, 2 Hz sine
    "stick_slip": (np.array([2.0, 3.0, 1.6, 0.5, 0.25]), 3e-5, 2e-3),
    "moving": (np.array([4.0, 6.0, 3.0, 0.8, 0.3]), 5e-4, 5e-3),
}


def reference_and_plant(robot, amplitude, dt, horizon=0.5):
    n = robot.n

    def rhs(_t, x, tau):
        q, qd, z = x[:n], x[n:2 * n], x[2 * n:]
        zdot, _ = robot.friction(qd, z)
        return np.concatenate([qd, robot.forward_dynamics(q, qd, tau, z), zdot])

    steps = int(round(horizon / dt))
    tau = robot.gravity(Q0) + amplitude * np.sin(2 * np.pi * 2.0 * dt * np.arange(steps))[:, None]
    plant = robot.rollout(robot.state(Q0), tau, dt)
    ref = [plant[0]]
    for k in range(steps):
        sol = solve_ivp(rhs, (0.0, dt), ref[-1], method="DOP853", rtol=1e-10, atol=1e-12, args=(tau[k],))
        ref.append(sol.y[:, -1])
    return plant, np.array(ref)


@pytest.mark.parametrize("case", CASES)
def test_plant_step_accuracy_at_servo_period(robot, case):
    amplitude, q_bound, qd_bound = CASES[case]
    n = robot.n
    errors = {}
    for dt in (1e-3, 5e-4):
        plant, ref = reference_and_plant(robot, amplitude, dt)
        assert np.all(np.isfinite(plant))
        errors[dt] = np.max(np.abs(plant[:, :n] - ref[:, :n]))
        if dt == 1e-3:
            assert np.ptp(ref[:, :n], axis=0).max() > (0.05 if case == "moving" else 0.01)
            assert errors[dt] < q_bound
            assert np.max(np.abs(plant[:, n:2 * n] - ref[:, n:2 * n])) < qd_bound
    assert errors[1e-3] / errors[5e-4] > 3.0             # converges at second order


def test_plant_step_stays_bounded_at_high_speed(robot):
    """Full torque on every joint for 1 s: fast, stiff bristles, and still finite and sane."""
    steps = 1000
    tau = np.tile(robot.limits.tau_max, (steps, 1))
    traj = robot.rollout(robot.state(Q0), tau, 1e-3)
    assert np.all(np.isfinite(traj))
    zmax = np.array([j["friction"]["fs"] / j["friction"]["sigma0"] for j in robot.manifest["joints"]])
    assert np.all(np.abs(traj[:, 2 * robot.n:]) <= zmax * (1 + 1e-9))   # |z| <= Fs/sigma0 always


def test_plant_step_equals_rollout(robot):
    tau = np.full((5, robot.n), 0.5)
    x = robot.state(Q0)
    traj = robot.rollout(x, tau, 1e-3)
    for k in range(5):
        x = robot.plant_step(x, tau[k], 1e-3)
        np.testing.assert_array_equal(x, traj[k + 1])


def test_the_plant_step_diverges_beyond_its_period_limit_and_the_simulation_says_so(tmp_path):
    """design.plant_period_limit: the explicit-midpoint rigid-body step holds a viscous rate r
    only while r dt <= 2 (the Z1 of example-robot-data: 1 N m s/rad on its 3.2e-4 kg m^2
    gripper, 0.56 ms).  planar2 with 40 N m s/rad on its second joint: the plant, released at
    0.5 rad/s with its gravity torque held, settles at 0.8x the limit and blows up at 1.25x;
    simulate refuses 1.25x in one line, and runs it without friction.  The ED-7220C's limit is
    0.15 s (its sigma1 of 19-27 N m s/rad damps through z, which the step advances exactly)."""
    from codegen.pipeline import generate
    from conftest import PLANAR2_TOML
    import ftc_core
    from ftc_core.design import gains_for_bandwidth, plant_period_limit
    from ftc_core.simulate import simulate
    from ftc_core.trajectory import Sinusoid

    text = PLANAR2_TOML.read_text()
    assert text.count("sigma2 = 0.1\n") == 1
    (tmp_path / "viscous.toml").write_text(text.replace("sigma2 = 0.1\n", "sigma2 = 40.0\n")
                                           .replace('name = "planar2"', 'name = "viscous2"'))
    folder, _ = generate(tmp_path / "viscous.toml", tmp_path / "generated")
    arm = ftc_core.load(folder)
    limit = plant_period_limit(arm)
    assert 1e-3 < limit < 1e-2
    q0 = np.array([0.3, 0.5])
    for dt, bounded in ((0.8 * limit, True), (2 * limit, False)):
        traj = arm.rollout(arm.state(q0, np.full(2, 0.5)), np.tile(arm.gravity(q0), (int(round(1.0 / dt)), 1)), dt)
        speed = np.abs(traj[:, 2:4]).max() if np.all(np.isfinite(traj)) else np.inf
        assert bool(speed < 20.0) is bounded
    gains = gains_for_bandwidth(arm, 5.0)
    with pytest.raises(ValueError, match=r"argument 'dt': the plant step is unstable at dt = .* on viscous2: joint"):
        simulate(arm, [Sinusoid(q, 0.0, 1.0) for q in q0], 1.0, gains, dt=1.25 * limit)
    simulate(arm, [Sinusoid(q, 0.0, 1.0) for q in q0], 1.0, gains, dt=1.25 * limit, friction=False)


def test_a_model_of_an_older_codegen_without_friction_damping_is_refused_in_one_line(robot):
    """A manifest from before the friction models declared their damping: plant_period_limit
    names the folder and says to regenerate it (StaleModel, which ftc campaign and ftc run
    report on the field 'robot'), instead of a KeyError."""
    import copy

    from ftc_core.design import StaleModel, plant_period_limit

    class Older:
        folder = robot.folder
        mass_matrix = staticmethod(robot.mass_matrix)
        manifest = copy.deepcopy(robot.manifest)

    for joint in Older.manifest["joints"]:
        del joint["friction"]["damping"]
    with pytest.raises(StaleModel, match=r"ed7220c: its manifest gives no friction damping per joint .* regenerate it"):
        plant_period_limit(Older())
