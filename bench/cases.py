"""The bench's cases: the motions and the two 10 s closed loops most rows measure, and the
inputs of each generated function as those loops met them (see bench/README.md).

- ClosedLoopCase: `simulate(...)` at 1 kHz with friction, gains_for_bandwidth(60 rad/s), the
  MOTION of tests/test_control.py, a quantised encoder and noisy velocity;
- FtcCase: `simulate_ftc(...)` with tick_params around the same gains, the MOTION and SENSING
  of tests/test_sensor_ftc.py and one sensor fault;
- Motion: the open-loop torques of the rollout row, recorded once in closed loop.

Both loops run through a LoopTimer, which times their one C call and copies every input it read.
"""
from __future__ import annotations

import ctypes
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from ftc_core.design import gains_for_bandwidth, tick_params  # noqa: E402
from ftc_core.sensor_faults import SensorFault  # noqa: E402
from ftc_core.simulate import simulate, simulate_ftc  # noqa: E402
from ftc_core.trajectory import Sinusoid  # noqa: E402
from loop_view import LoopView  # noqa: E402

DT = 1e-3
SIM_SECONDS = 10.0
# The closed-loop case, as tests/test_control.py: 60 rad/s gains, quantised encoder, noisy velocity.
BANDWIDTH = 60.0
MOTION = [Sinusoid(0.0, 0.3, 0.2, ramp=1.0), Sinusoid(-0.5, 0.25, 0.25, ramp=1.0),
          Sinusoid(0.8, 0.3, 0.3, ramp=1.0), Sinusoid(0.3, 0.3, 0.35, ramp=1.0),
          Sinusoid(0.0, 0.5, 0.4, ramp=1.0)]
SENSING = dict(q_quantum=np.radians(1 / 48), v_noise_std=0.002, seed=1)
# The full-FTC case, as tests/test_sensor_ftc.py (its MOTION is the one above): two encoders per
# joint, each quantised at 1/48 degree with 1e-4 rad noise of its own, velocity from the observers;
# tick_params around the 60 rad/s gains; plus one sensor fault, the shoulder primary's +0.3 rad offset at 5 s.
FTC_SENSING = dict(q_quantum=np.radians(1 / 48), noise_std=1e-4, seed=3)
FTC_SENSOR_FAULT = dict(joint=1, encoder="primary", kind="offset", t0=5.0, magnitude=0.3)
INPUT_TICKS = tuple(range(1000, 10_000, 1000))   # callgrind inputs: ticks at t = 1, 2, ..., 9 s


def input_ticks_label() -> str:
    return f"{len(INPUT_TICKS)} ticks (t = {INPUT_TICKS[0] * DT:g}..{INPUT_TICKS[-1] * DT:g} s)"


class Motion:
    """Track q_ref(t) = q0 + A (1 - cos wt) with gravity compensation plus PD, tau clipped.

    Open-loop "gravity at the start pose plus a sinusoid" makes this arm fall over (no
    stable pose lies inside its joint limits), so the torques are recorded once in a
    closed-loop pass of plant_step calls and then replayed: the replay is open loop,
    deterministic, and retraces the closed-loop motion exactly."""

    def __init__(self, robot):
        lim = robot.limits
        span = lim.q_max - lim.q_min
        self.q0 = lim.q_min + 0.4 * span                      # a non-trivial pose
        self.x0 = robot.state(self.q0)
        self.amp = 0.1 * span
        self.omega = 0.5 * lim.qd_max / self.amp              # peak reference speed qd_max / 2
        inertia = np.diag(robot.mass_matrix(self.q0))
        self.kp, self.kd = inertia * 15.0**2, inertia * 2 * 0.7 * 15.0   # 15 rad/s, damping 0.7
        self.tau_max = lim.tau_max

    def torque(self, t, q, qd, gravity):
        ref = self.q0 + self.amp * (1 - np.cos(self.omega * t))
        ref_d = self.amp * self.omega * np.sin(self.omega * t)
        tau = np.ravel(gravity(q)) + self.kp * (ref - q) + self.kd * (ref_d - qd)
        return np.clip(tau, -self.tau_max, self.tau_max)

    def record(self, robot, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """(tau (steps, n), states (steps + 1, nx)) of the closed loop at 1 kHz."""
        n = robot.n
        tau, traj = np.empty((steps, n)), np.empty((steps + 1, robot.nx))
        traj[0] = self.x0
        for k in range(steps):
            x = traj[k]
            tau[k] = self.torque(k * DT, x[:n], x[n:2 * n], robot.gravity)
            traj[k + 1] = robot.plant_step(x, tau[k], DT)
        return tau, traj


def closed_loop_references(robot) -> list:
    """MOTION (tests/test_control.py) for a 5-joint arm, else slow sinusoids about mid-range."""
    if robot.n == len(MOTION):
        return MOTION
    mid, span = (robot.limits.q_min + robot.limits.q_max) / 2, robot.limits.q_max - robot.limits.q_min
    return [Sinusoid(m, 0.1 * s, 0.2 + 0.05 * i, ramp=1.0) for i, (m, s) in enumerate(zip(mid, span))]


def c_array(address: int, *shape: int) -> np.ndarray:
    """A copy of the doubles at `address` (an io struct's pointer field)."""
    return np.ctypeslib.as_array(ctypes.cast(address, ctypes.POINTER(ctypes.c_double)), shape).copy()


def copy_io_inputs(robot, io) -> dict:
    """Copies of everything <robot>_closed_loop reads from its io struct (its arrays are freed
    when simulate returns)."""
    n, steps = robot.n, io.steps
    ctrl = robot.manifest["controller"]
    return dict(steps=steps, dt=io.dt, friction=io.friction, q_quantum=io.q_quantum,
                x0=c_array(io.x0, robot.nx), xc0=c_array(io.xc0, ctrl["state_size"]),
                p=c_array(io.p, ctrl["param_count"]), ref=c_array(io.ref, steps, 3 * n),
                **{name: c_array(getattr(io, name), steps, n) for name in ("f_add", "loe", "q_noise", "v_noise")})


FTC_PER_JOINT = ("f_add", "loe")                                    # steps x n
FTC_PER_ENCODER = ("noise", "gain", "offset", "stuck", "invalid")   # steps x 2n


def copy_ftc_io_inputs(robot, io) -> dict:
    """Copies of everything <robot>_ftc_loop reads from its io struct (simulate_ftc frees them)."""
    n, steps = robot.n, io.steps
    tick = robot.manifest["controller"]["tick"]
    return dict(steps=steps, dt=io.dt, friction=io.friction, q_quantum=io.q_quantum,
                x0=c_array(io.x0, robot.nx), s0=c_array(io.s0, tick["state_size"]),
                p=c_array(io.p, tick["param_count"]), ref=c_array(io.ref, steps, 3 * n),
                **{name: c_array(getattr(io, name), steps, n) for name in FTC_PER_JOINT},
                **{name: c_array(getattr(io, name), steps, 2 * n) for name in FTC_PER_ENCODER})


class LoopTimer:
    """Times the one-call C loops that simulations of `view` make: each call's wall time is
    appended to `seconds`; with copy, `io` = copy(robot, io) of the last call (made after the
    clock stops, but inside the caller's simulate(...), while the io arrays are alive)."""

    def __init__(self, robot, copy=None):
        self.robot, self.copy = robot, copy
        self.seconds: list[float] = []
        self.io: dict | None = None
        self.view = LoopView(robot, self._timed)

    def _timed(self, c_call, io) -> int:
        start = time.perf_counter()
        status = c_call(io)
        self.seconds.append(time.perf_counter() - start)
        if self.copy is not None:
            self.io = self.copy(self.robot, io)
        return status


@dataclass
class ClosedLoopCase:
    """One 10 s closed-loop simulation: its arguments, its result and the C call's inputs."""

    references: list
    params: object            # ftc_core.controller.ControllerParams
    result: object            # ftc_core.simulate.SimulationResult
    io: dict                  # copy_io_inputs of its <robot>_closed_loop call

    @classmethod
    def run(cls, robot) -> "ClosedLoopCase":
        references = closed_loop_references(robot)
        params = gains_for_bandwidth(robot, BANDWIDTH, dt=DT)
        timer = LoopTimer(robot, copy_io_inputs)
        result = cls.simulate(timer.view, references, params)
        return cls(references, params, result, timer.io)

    @staticmethod
    def simulate(robot, references, params):
        return simulate(robot, references, SIM_SECONDS, params, dt=DT, **SENSING)


def ftc_sensor_faults(robot) -> tuple:
    """FTC_SENSOR_FAULT, on the last joint if the robot has fewer than two."""
    return (SensorFault(**{**FTC_SENSOR_FAULT, "joint": min(FTC_SENSOR_FAULT["joint"], robot.n - 1)}),)


@dataclass
class FtcCase:
    """One 10 s full-FTC simulation (simulate_ftc): arguments, result, the C call's inputs."""

    references: list
    params: object            # ftc_core.controller.TickParams
    sensor_faults: tuple
    result: object            # ftc_core.simulate.FtcResult
    io: dict                  # copy_ftc_io_inputs of its <robot>_ftc_loop call

    @classmethod
    def run(cls, robot) -> "FtcCase":
        references = closed_loop_references(robot)
        params = tick_params(robot, gains_for_bandwidth(robot, BANDWIDTH, dt=DT))
        faults = ftc_sensor_faults(robot)
        timer = LoopTimer(robot, copy_ftc_io_inputs)
        result = cls.simulate(timer.view, references, params, faults)
        return cls(references, params, faults, result, timer.io)

    @staticmethod
    def simulate(robot, references, params, sensor_faults):
        return simulate_ftc(robot, references, SIM_SECONDS, params, dt=DT, sensor_faults=sensor_faults,
                            **FTC_SENSING)


def ftc_tick_inputs(case: FtcCase, k: int) -> list:
    """<robot>_ftc_tick's inputs (manifest order: y, ref, s, p, dt) as the FTC loop met them at
    tick k: the readings it was fed, the reference, the tick state before the tick."""
    res, io = case.result, case.io
    return [res.y[k], res.ref[k], res.s[k], io["p"], [io["dt"]]]


def encoder(x_q: np.ndarray, noise: np.ndarray, quantum: float) -> np.ndarray:
    """The measured position, as <robot>_closed_loop computes it."""
    reading = x_q + noise
    return quantum * np.floor(reading / quantum + 0.5) if quantum > 0 else reading


def tick_inputs(robot, case: ClosedLoopCase, k: int) -> dict[str, list]:
    """Each benchmarked function's inputs (manifest order) as the closed loop met them at tick k."""
    n, io, res = robot.n, case.io, case.result
    x = res.x[k]
    q, qd, z = x[:n], x[n:2 * n], x[2 * n:]
    applied = res.applied_torque[k]
    dt, friction = [io["dt"]], [io["friction"]]
    return {
        "controller_step": [encoder(q, io["q_noise"][k], io["q_quantum"]), qd + io["v_noise"][k],
                            io["ref"][k], res.xc[k], io["p"], dt],
        "plant_step": [x, applied, dt, friction],
        "forward_dynamics": [q, qd, applied, z, friction],
        "mass_matrix": [q],
        "coriolis_matrix": [q, qd],
        "gravity": [q],
    }


def function_inputs(robot, case: ClosedLoopCase, ftc_case: FtcCase, k: int) -> dict[str, list]:
    """Every generated function's inputs (manifest order) at tick k of the closed-loop cases."""
    n, io, res = robot.n, case.io, case.result
    inputs = tick_inputs(robot, case, k)
    x = res.x[k]
    q, qd, z = x[:n], x[n:2 * n], x[2 * n:]
    inputs.update(energy=[q, qd, z], friction=[qd, z],
                  error_dynamics=[np.zeros(3 * n), np.zeros(n), io["ref"][k], io["p"]])
    inputs["ftc_tick"] = ftc_tick_inputs(ftc_case, k)
    return {name: inputs[name] for name in robot.functions if name in inputs}
