"""Row 4, the alternatives to one C call, on the same model and inputs: `sympy.lambdify` of the
Lagrangian and LuGre terms with numpy.linalg.solve, scipy's solve_ivp on that right-hand side,
and the closed loop as a Python loop of generated calls."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from cases import DT, SIM_SECONDS, ClosedLoopCase, Motion, encoder
from table import Row
from walltime import best_time, per_call_us

PYTHON_LOOP_SECONDS = 1.0


class LambdifiedModel:
    """The same model through `sympy.lambdify`: M, C, G from the Lagrangian model with
    s_i -> sin q_i, c_i -> cos q_i, and the friction models' terms of codegen/friction.py."""

    def __init__(self, robot_file: Path):
        import sympy as sp

        from codegen.friction import joint_states, state_count
        from codegen.lagrange import derive_lagrange
        from codegen.robot_description import load_robot

        desc = load_robot(robot_file)
        model = derive_lagrange(desc)
        self.n = n = desc.n
        q = sp.symbols(f"q0:{n}", real=True)
        qd = sp.symbols(f"qd0:{n}", real=True)
        z = sp.symbols(f"z0:{state_count(desc.joints)}", real=True)
        trig = {s: sp.sin(qi) for s, qi in zip(model.trig.sin_symbols, q)}
        trig.update({c: sp.cos(qi) for c, qi in zip(model.trig.cos_symbols, q)})
        force, zdot = [], []
        for i, (joint, zi) in enumerate(zip(desc.joints, joint_states(z, desc.joints))):
            terms = joint.friction.at(qd[i], zi)
            zdot.extend(terms.rate)
            force.append(terms.force)
        opts = dict(modules="numpy", cse=True)
        self.mass = sp.lambdify([q], model.mass_expr().xreplace(trig), **opts)
        self.coriolis = sp.lambdify([q, qd], model.coriolis_expr(sp.Matrix(qd)).xreplace(trig), **opts)
        self.gravity = sp.lambdify([q], model.gravity_expr().xreplace(trig), **opts)
        self.friction = sp.lambdify([qd, z], [sp.Matrix(force), sp.Matrix(zdot)], **opts)

    def _qdd_zdot(self, q, qd, tau, z):
        force, zdot = self.friction(qd, z)
        bias = self.coriolis(q, qd) @ qd + self.gravity(q).ravel() + force.ravel()
        return np.linalg.solve(self.mass(q), tau - bias), zdot.ravel()

    def forward_dynamics(self, q, qd, tau, z):
        return self._qdd_zdot(q, qd, tau, z)[0]

    def rhs(self, t, x, motion: Motion):
        """x' for x = [q, qd, z] under the motion's feedback law (evaluated continuously)."""
        n = self.n
        q, qd, z = x[:n], x[n:2 * n], x[2 * n:]
        qdd, zdot = self._qdd_zdot(q, qd, motion.torque(t, q, qd, self.gravity), z)
        return np.concatenate([qd, qdd, zdot])


def measure_lambdify(robot, motion: Motion, lam: LambdifiedModel, calls: int, repeats: int,
                     fd_py_us: float, fd_raw_us: float, setup_s: float) -> Row:
    n = robot.n
    q, qd, z = motion.q0, 0.3 * np.ones(n), 1e-4 * np.ones(robot.nz)
    tau = robot.gravity(q)
    err = np.abs(lam.forward_dynamics(q, qd, tau, z) - robot.forward_dynamics(q, qd, tau, z)).max()
    us = per_call_us(lambda: lam.forward_dynamics(q, qd, tau, z), calls, repeats)
    notes = (f"{us / fd_py_us:.1f}x the C call from Python, {us / fd_raw_us:.0f}x the raw C; "
             f"max |Δqdd| vs C {err:.1e}; derive + lambdify {setup_s:.1f} s")
    return Row("4 alternatives", "`sympy.lambdify` FD (numpy, cse) + `numpy.linalg.solve`, per call",
               f"{us:.1f} µs", "—", notes, us, "us")


def measure_solve_ivp(robot, motion: Motion, lam: LambdifiedModel, horizon: float,
                      rollout_s: float, traj: np.ndarray) -> Row:
    from scipy.integrate import solve_ivp

    start = time.perf_counter()
    sol = solve_ivp(lam.rhs, (0.0, horizon), motion.x0, method="RK45", rtol=1e-6, atol=1e-9,
                    args=(motion,))
    seconds = time.perf_counter() - start
    extrapolated = seconds * SIM_SECONDS / horizon
    n = robot.n
    dq = np.abs(sol.y[:n, -1] - traj[int(round(horizon / DT)), :n]).max()
    status = "ok" if sol.status == 0 else sol.message
    notes = (f"{horizon:g} s took {seconds:.2f} s ({sol.nfev:,} rhs calls, {sol.t.size - 1:,} steps, "
             f"{status}), extrapolated linearly; {extrapolated / rollout_s:,.0f}x the one-C-call "
             f"rollout; |Δq| vs rollout at {horizon:g} s {dq:.1e} rad")
    return Row("4 alternatives", "scipy `solve_ivp` RK45 (1e-6/1e-9) on lambdified rhs, 10 s",
               f"{extrapolated:.1f} s (extrapolated)", "—", notes, extrapolated, "s")


def python_closed_loop(robot, io: dict, ticks: int) -> np.ndarray:
    """The closed loop of <robot>_closed_loop as a Python loop of controller_step and
    plant_step calls, on the same inputs; returns the states (ticks + 1, nx)."""
    n = robot.n
    controller_step = robot.functions["controller_step"]
    dt, friction, quantum, p = io["dt"], io["friction"], io["q_quantum"], io["p"]
    x, xc = io["x0"], io["xc0"]
    traj = np.empty((ticks + 1, robot.nx))
    traj[0] = x
    for k in range(ticks):
        q = encoder(x[:n], io["q_noise"][k], quantum)
        tau, xc, _ = controller_step(q, x[n:2 * n] + io["v_noise"][k], io["ref"][k], xc, p, dt)
        x = traj[k + 1] = robot.plant_step(x, (1 - io["loe"][k]) * tau + io["f_add"][k], dt, friction)
    return traj


def measure_python_loop(robot, case: ClosedLoopCase, repeats: int, c_s: float, whole_s: float) -> Row:
    ticks = int(round(PYTHON_LOOP_SECONDS / DT))
    traj = python_closed_loop(robot, case.io, ticks)
    dx = np.abs(traj - case.result.x[:ticks + 1]).max()
    seconds = best_time(lambda: python_closed_loop(robot, case.io, ticks), repeats)
    extrapolated = seconds * SIM_SECONDS / PYTHON_LOOP_SECONDS
    notes = (f"best of {repeats} runs of {PYTHON_LOOP_SECONDS:g} s ({seconds * 1e3:.0f} ms, "
             f"{seconds / ticks * 1e6:.1f} µs/tick), extrapolated linearly; "
             f"{extrapolated / whole_s:.0f}x the whole `simulate(...)`, {extrapolated / c_s:.0f}x its C call; "
             f"same inputs as row 2, max |Δx| vs it {dx:.0e}")
    return Row("4 alternatives", "Python loop of `controller_step` + `plant_step` calls, 10 s closed loop",
               f"{extrapolated * 1e3:.0f} ms (extrapolated)", "—", notes, extrapolated * 1e3, "ms")
