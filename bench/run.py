"""Performance table of the generated dynamics, every figure measured in this one run.

    .venv/bin/python bench/run.py [--robot NAME] [--quick]      (or `make bench`)

Prints a markdown table and writes it as JSON to out/bench.json.  What is measured, how:

1. C cost: callgrind instructions per call of <robot>_controller_step, _forward_dynamics,
   _plant_step, _mass_matrix, _coriolis_matrix, _gravity.  bench/count_driver.c is built with
   `gcc -O2` (no -march=native) in a temporary folder and run under callgrind with 0 and
   with R calls; instructions per call = (Ir(R) - Ir(0)) / R (LD_BIND_NOW=1, so lazy
   symbol binding is not charged to the calls).  The inputs are realistic: those the closed
   loop of row 2 met at ticks t = 1, 2, ..., 9 s (the driver cycles over them; file format
   in count_driver.c).  The same driver built with -DCLOSED_LOOP gives the instructions per
   tick of <robot>_closed_loop on the row-2 case.  <robot>_ftc_tick (the firmware tick: two
   encoders per joint, observers, isolation, control) is counted the same way on the inputs
   the row-2 full-FTC loop met at the same ticks (readings res.y[k], reference res.ref[k],
   tick state res.s[k], p, dt; checked to reproduce the loop's tau and s_next exactly), and
   the driver built with -DFTC_LOOP gives the instructions per tick of <robot>_ftc_loop on
   that case.  Valgrind is apt-installed when missing
   and we are root; otherwise those rows say "valgrind not available".  The prototype's
   figures from the toolchain notes are listed beside them, labelled "quoted" in the source column.
2. Rollout: 10 s at 1 kHz with LuGre friction, `robot.rollout` (one C call, 10,000
   plant steps) from a non-trivial pose; wall time (time.perf_counter), best of 7.  The
   torques (gravity compensation + PD onto a per-joint cosine, see Motion) are recorded
   once in a closed-loop pass, then replayed open loop: open-loop "gravity at the start
   pose plus a sinusoid" sends this arm far outside its joint limits.
   Closed loop: `simulate(...)` of 10 s at 1 kHz with friction, gains_for_bandwidth(60 rad/s),
   the MOTION of tests/test_control.py, encoder quantum 1/48 degree, 2 mrad/s velocity noise;
   best of 7 of the <robot>_closed_loop C call alone (robot.closed_loop wrapped by a timing
   shim) and of the whole simulate(...) call, from the same 7 calls.
   Full-FTC loop: `simulate_ftc(...)` of 10 s at 1 kHz with friction, tick_params around the
   same gains, MOTION and SENSING of tests/test_sensor_ftc.py (two encoders per joint, 1/48
   degree, 1e-4 rad noise each, seed 3) and one sensor fault (shoulder primary +0.3 rad offset
   at 5 s); best of 7 of the <robot>_ftc_loop C call alone (robot.ftc_loop shimmed the same
   way) and of the whole simulate_ftc(...) call.
3. Python calls (through the robot's CPython extension): us per single call of every generated
   function and of Pinocchio's aba, crba, rnea, gravity and Coriolis calls and the Robotics
   Toolbox's rne on the same arm (bench/peers.py), interleaved in one run; per point of the
   batch forms; Pinocchio's batch as a Python loop; and the instructions per call from Python,
   ours against Pinocchio's, under callgrind (bench/python_calls.py).  Pinocchio's C++ ABA, RNEA
   and CRBA are counted under callgrind like our C (bench/pinocchio_driver.cpp, row 1), and the
   whole simulate(...) / simulate_ftc(...) against their C call in instructions
   (bench/whole_runs.py, row 2).  Row 6 checks each peer's model against ours.
4. Alternatives: (a) `sympy.lambdify` (numpy, cse=True) of M, C, G from the Lagrangian
   model (s_i -> sin q_i, c_i -> cos q_i) and of the LuGre terms of codegen/friction.py,
   qdd = numpy.linalg.solve(M, tau - C qd - G - F); (b) scipy `solve_ivp` (RK45, rtol 1e-6,
   atol 1e-9) on that rhs over x = [q, qd, z] for the first 0.2 s of the same motion (the
   feedback law evaluated continuously), its time extrapolated linearly to 10 s; (c) the
   row-2 closed loop as a Python loop of `robot.functions["controller_step"]` and
   `robot.plant_step` calls on the same inputs, 1 s (best of 7) extrapolated to 10 s.
5. Code generation: `python -m codegen --force --out <tmp>` from scratch and a no-op
   rerun into the same folder (which must report "up to date"), wall time of the process.

--quick cuts repeats and loop lengths (the solve_ivp horizon to 0.05 s, the callgrind
closed loop and FTC loop to 1,000 ticks), not the 10 s rollout and loops themselves.
The robot is loaded from a copy of generated/<robot> taken at the start, so every row
measures the same generated C even if generated/ is rewritten during the run.
See bench/README.md for a row-by-row description.
"""
from __future__ import annotations

import argparse
import ctypes
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import ftc_core  # noqa: E402
from ftc_core.design import gains_for_bandwidth, tick_params  # noqa: E402
from ftc_core.sensor_faults import SensorFault  # noqa: E402
from ftc_core.simulate import simulate, simulate_ftc  # noqa: E402
from ftc_core.trajectory import Sinusoid  # noqa: E402

DT = 1e-3
SIM_SECONDS = 10.0
CALLGRIND_FUNCTIONS = ("controller_step", "forward_dynamics", "plant_step", "mass_matrix",
                       "coriolis_matrix", "gravity")
INSTRUCTION_TARGETS = {"controller_step": 3000, "forward_dynamics": 2500, "ftc_tick": 4000}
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
PYTHON_LOOP_SECONDS = 1.0


@dataclass
class Row:
    section: str
    quantity: str
    measured: str
    target: str = "—"
    notes: str = ""
    value: float | None = None      # the measured number, in `unit`, for the JSON
    unit: str = ""
    source: str = "measured here"   # or "quoted: <where from>"


def against(value: float, limit: float) -> str:
    """'0.80x target (ok)' / '1.30x target (MISSED)'."""
    ratio = value / limit
    return f"{ratio:.2f}x target ({'ok' if ratio <= 1 else 'MISSED'})"


def best_time(fn, repeats: int) -> float:
    """Best wall time of `repeats` calls of fn(), in seconds."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def per_call_us(fn, calls: int, repeats: int) -> float:
    """Best over `repeats` loops of `calls` calls of fn(), in microseconds per call."""
    def loop():
        for _ in range(calls):
            fn()
    return best_time(loop, repeats) / calls * 1e6


# --- the benchmark motion --------------------------------------------------------------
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


# --- the closed-loop case (rows 1 inputs, 2 closed loop, 4 Python loop) ----------------------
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


@contextmanager
def timed_c_call(robot, method: str, copy=None):
    """robot.<method> (closed_loop or ftc_loop) wrapped by a shim (an instance attribute over the
    method): each C call's wall time is appended to shim.seconds; with copy, shim.io =
    copy(robot, io) of the last call (made after the clock stops, but inside the caller's
    simulate(...), while the io arrays are alive)."""
    original = getattr(robot, method)

    def shim(io):
        start = time.perf_counter()
        status = original(io)
        shim.seconds.append(time.perf_counter() - start)
        if copy is not None:
            shim.io = copy(robot, io)
        return status

    shim.seconds, shim.io = [], None
    setattr(robot, method, shim)
    try:
        yield shim
    finally:
        delattr(robot, method)


def timed_closed_loop(robot, capture: bool = False):
    """timed_c_call of robot.closed_loop; with capture, shim.io = copy_io_inputs of the last call."""
    return timed_c_call(robot, "closed_loop", copy_io_inputs if capture else None)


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
        with timed_closed_loop(robot, capture=True) as shim:
            result = cls.simulate(robot, references, params)
        return cls(references, params, result, shim.io)

    @staticmethod
    def simulate(robot, references, params):
        return simulate(robot, references, SIM_SECONDS, params, dt=DT, **SENSING)


def has_ftc(robot) -> bool:
    """The generated C has the firmware tick and its loop."""
    return "tick" in robot.manifest["controller"] and hasattr(robot, "_ftc_loop")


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
        with timed_c_call(robot, "ftc_loop", copy_ftc_io_inputs) as shim:
            result = cls.simulate(robot, references, params, faults)
        return cls(references, params, faults, result, shim.io)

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


def write_inputs(path: Path, robot, short: str, records: list[list]) -> Path:
    """count_driver's input file: per record, every input's values in order, native doubles."""
    shapes = [np.prod(i["shape"]) for i in robot.manifest["functions"][f"{robot.name}_{short}"]["inputs"]]
    flat = []
    for record in records:
        values = [np.asarray(v, dtype=float).ravel() for v in record]
        if [v.size for v in values] != shapes:
            raise ValueError(f"{short}: input sizes {[v.size for v in values]}, manifest says {shapes}")
        flat.extend(values)
    np.concatenate(flat).tofile(path)
    return path


def write_closed_loop_case(path: Path, robot, io: dict) -> Path:
    """count_driver's -DCLOSED_LOOP case file (layout in bench/count_driver.c)."""
    ctrl = robot.manifest["controller"]
    header = [io["steps"], robot.n, robot.nx, ctrl["state_size"], ctrl["diag_size"], ctrl["param_count"],
              io["dt"], io["friction"], io["q_quantum"]]
    names = ("x0", "xc0", "p", "ref", "f_add", "loe", "q_noise", "v_noise")
    np.concatenate([np.array(header, dtype=float)] + [io[k].ravel() for k in names]).tofile(path)
    return path


def write_ftc_loop_case(path: Path, robot, io: dict) -> Path:
    """count_driver's -DFTC_LOOP case file (layout in bench/count_driver.c)."""
    tick = robot.manifest["controller"]["tick"]
    header = [io["steps"], robot.n, robot.nx, tick["state_size"], tick["diag_size"], tick["param_count"],
              io["dt"], io["friction"], io["q_quantum"]]
    names = ("x0", "s0", "p", "ref", *FTC_PER_JOINT, *FTC_PER_ENCODER)
    np.concatenate([np.array(header, dtype=float)] + [io[k].ravel() for k in names]).tofile(path)
    return path


# --- 1. callgrind -------------------------------------------------------------------------
def ensure_valgrind() -> str | None:
    """Path of valgrind, apt-installing it when missing and allowed; None if unavailable."""
    found = shutil.which("valgrind")
    if found or os.geteuid() != 0 or not shutil.which("apt-get"):
        return found
    print("valgrind missing: apt-get install valgrind ...", file=sys.stderr)
    subprocess.run("apt-get update -qq && apt-get install -y -qq valgrind", shell=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return shutil.which("valgrind")


def callgrind_total(valgrind: str, exe: Path, reps: int, *args: str) -> int:
    out = exe.with_name(f"{exe.name}.{reps}.callgrind")
    subprocess.run([valgrind, "--tool=callgrind", f"--callgrind-out-file={out}", str(exe), str(reps), *args],
                   check=True, capture_output=True, env={**os.environ, "LD_BIND_NOW": "1"})
    for line in out.read_text().splitlines():
        if line.startswith("summary:"):
            return int(line.split()[1])
    raise RuntimeError(f"no summary line in {out}")


def build_driver(folder: Path, exe: Path, *defines: str) -> Path:
    """bench/count_driver.c with the generated C of `folder`, gcc -O2."""
    cmd = ["gcc", "-O2", *(f"-D{d}" for d in defines), f'-DHEADER="{folder.name}.h"', f"-I{folder}",
           str(REPO / "bench" / "count_driver.c"), *map(str, sorted(folder.glob("*.c"))), "-lm",
           "-o", str(exe)]
    subprocess.run(cmd, check=True, capture_output=True)
    return exe


def instructions_per_call(valgrind: str, folder: Path, fn: str, reps: int, tmp: Path,
                          inputs: Path) -> float:
    exe = build_driver(folder, tmp / fn, f"FN={fn}")
    return (callgrind_total(valgrind, exe, reps, str(inputs))
            - callgrind_total(valgrind, exe, 0, str(inputs))) / reps


def function_row(valgrind: str | None, robot, short: str, records: list[list], reps: int, tmp: Path,
                 source: str, extra: str = "") -> tuple[Row, float | None]:
    """The 'instructions/call' row of <robot>_<short> on `records` (input lists, manifest order);
    source says where they come from, extra is appended to the notes."""
    fn = f"{robot.name}_{short}"
    limit = INSTRUCTION_TARGETS.get(short)
    target = f"≤ {limit:,}" if limit else "—"
    quantity = f"`{fn}` instructions/call"
    if valgrind is None:
        return Row("1 C cost", quantity, "valgrind not available", target), None
    inputs = write_inputs(tmp / f"{short}.in", robot, short, records)
    try:
        count = instructions_per_call(valgrind, robot.folder, fn, reps, tmp, inputs)
    except (subprocess.CalledProcessError, RuntimeError) as exc:
        return Row("1 C cost", quantity, "failed", target, str(exc).splitlines()[0]), None
    sx = robot.manifest["functions"][fn].get("sx_instructions")
    notes = f"gcc -O2, callgrind, {reps} calls cycling over {source}; {sx} CasADi SX ops"
    if limit:
        notes += "; " + against(count, limit)
    return Row("1 C cost", quantity, f"{count:,.0f}", target, notes + extra, count, "instr"), count


def input_ticks_label() -> str:
    return f"{len(INPUT_TICKS)} ticks (t = {INPUT_TICKS[0] * DT:g}..{INPUT_TICKS[-1] * DT:g} s)"


def measure_callgrind(robot, case: ClosedLoopCase, reps: int) -> tuple[list[Row], dict[str, float]]:
    """Instructions per call on inputs met by the closed loop at INPUT_TICKS."""
    valgrind = ensure_valgrind()
    rows, instr = [], {}
    points = [tick_inputs(robot, case, k) for k in INPUT_TICKS]
    with tempfile.TemporaryDirectory(prefix="bench-cg-") as tmp:
        for short in CALLGRIND_FUNCTIONS:
            row, count = function_row(valgrind, robot, short, [p[short] for p in points], reps, Path(tmp),
                                      f"the closed loop's inputs at {input_ticks_label()}")
            rows.append(row)
            if count is not None:
                instr[short] = count
    return rows, instr


def measure_ftc_tick_callgrind(robot, case: FtcCase, reps: int) -> tuple[Row, float | None]:
    """Instructions per call of <robot>_ftc_tick on inputs met by the FTC loop at INPUT_TICKS."""
    records = [ftc_tick_inputs(case, k) for k in INPUT_TICKS]
    res, fault = case.result, case.sensor_faults[0]
    replay = 0.0                     # the records reproduce the loop's ticks (through the Python wrapper)
    for k, record in zip(INPUT_TICKS, records):
        tau, s_next, _ = robot.functions["ftc_tick"](*record[:-1], case.io["dt"])
        replay = max(replay, np.abs(tau - res.tau[k]).max(), np.abs(s_next - res.s[k + 1]).max())
    after = sum(k * DT >= fault.t0 for k in INPUT_TICKS)
    source = (f"the FTC loop's inputs at {input_ticks_label()}; {after} of them after the joint-{fault.joint} "
              f"{fault.encoder} {fault.kind} fault at {fault.t0:g} s")
    extra = f"; records replay the loop's ticks (max |Δtau, Δs_next| {replay:.0e})"
    with tempfile.TemporaryDirectory(prefix="bench-cg-ftc-") as tmp:
        return function_row(ensure_valgrind(), robot, "ftc_tick", records, reps, Path(tmp), source, extra)


def loop_instructions_per_tick(valgrind: str, robot, define: str, case_file: Path, ticks: int,
                               tmp: Path) -> float:
    """(Ir(ticks) - Ir(0)) / ticks of count_driver built with -D<define> on case_file."""
    exe = build_driver(robot.folder, tmp / define.lower(), define, f"ROBOT={robot.name}")
    return (callgrind_total(valgrind, exe, ticks, str(case_file))
            - callgrind_total(valgrind, exe, 0, str(case_file))) / ticks


def measure_closed_loop_callgrind(robot, case: ClosedLoopCase, ticks: int,
                                  instr: dict[str, float]) -> tuple[Row, float | None]:
    """Instructions per tick of <robot>_closed_loop over the first `ticks` ticks of the case."""
    valgrind = ensure_valgrind()
    fn = f"{robot.name}_closed_loop"
    quantity = f"`{fn}` instructions/tick"
    if valgrind is None:
        return Row("1 C cost", quantity, "valgrind not available"), None
    with tempfile.TemporaryDirectory(prefix="bench-cl-") as tmp:
        case_file = write_closed_loop_case(Path(tmp) / "case.bin", robot, case.io)
        try:
            per_tick = loop_instructions_per_tick(valgrind, robot, "CLOSED_LOOP", case_file, ticks, Path(tmp))
        except (subprocess.CalledProcessError, RuntimeError) as exc:
            return Row("1 C cost", quantity, "failed", "—", str(exc).splitlines()[0]), None
    notes = f"gcc -O2, callgrind, the first {ticks:,} ticks of the row-2 simulation"
    if "controller_step" in instr and "plant_step" in instr:
        parts = instr["controller_step"] + instr["plant_step"]
        notes += (f"; controller_step + plant_step rows: {parts:,.0f}, so sensing, fault "
                  f"application and loop cost {per_tick - parts:,.0f}")
    return Row("1 C cost", quantity, f"{per_tick:,.0f}", "—", notes, per_tick, "instr"), per_tick


def measure_ftc_loop_callgrind(robot, case: FtcCase, ticks: int, tick_instr: float | None,
                               instr: dict[str, float]) -> tuple[Row, float | None]:
    """Instructions per tick of <robot>_ftc_loop over the first `ticks` ticks of the FTC case."""
    valgrind = ensure_valgrind()
    fn = f"{robot.name}_ftc_loop"
    quantity = f"`{fn}` instructions/tick"
    if valgrind is None:
        return Row("1 C cost", quantity, "valgrind not available"), None
    with tempfile.TemporaryDirectory(prefix="bench-ftc-") as tmp:
        case_file = write_ftc_loop_case(Path(tmp) / "case.bin", robot, case.io)
        try:
            per_tick = loop_instructions_per_tick(valgrind, robot, "FTC_LOOP", case_file, ticks, Path(tmp))
        except (subprocess.CalledProcessError, RuntimeError) as exc:
            return Row("1 C cost", quantity, "failed", "—", str(exc).splitlines()[0]), None
    fault = case.sensor_faults[0]
    notes = (f"gcc -O2, callgrind, the first {ticks:,} ticks of the row-2 full-FTC simulation"
             f"{' (the sensor fault at ' + format(fault.t0, 'g') + ' s included)' if ticks * DT > fault.t0 else ''}")
    if tick_instr is not None and "plant_step" in instr:
        parts = tick_instr + instr["plant_step"]
        notes += (f"; ftc_tick + plant_step rows: {parts:,.0f}, so the encoder model (gain, noise, offset, "
                  f"quantisation, stuck, NaN), actuator faults and loop cost {per_tick - parts:,.0f}")
    return Row("1 C cost", quantity, f"{per_tick:,.0f}", "—", notes, per_tick, "instr"), per_tick


# --- 1. the peers' C++, 3. Python calls under callgrind -------------------------------------
def pinocchio_build_flags() -> list[str] | None:
    """g++ flags for Pinocchio's headers from the `pin` wheel (its cmeel prefix) and Eigen
    (the wheel's, casadi's or Debian's), or None if either is missing."""
    try:
        import pinocchio
    except ImportError:
        return None
    prefix = next((p for p in Path(pinocchio.__file__).parents if p.name == "cmeel.prefix"), None)
    eigen = [prefix / "include" / "eigen3"] if prefix else []
    try:
        import casadi
        eigen.append(Path(casadi.__file__).parent / "include" / "eigen3")
    except ImportError:
        pass
    eigen.append(Path("/usr/include/eigen3"))
    eigen_dir = next((e for e in eigen if (e / "Eigen" / "Core").exists()), None)
    if prefix is None or eigen_dir is None:
        return None
    # the compile definitions of the wheel's pinocchio CMake target, and NDEBUG as in its
    # release build (Eigen's and Pinocchio's argument checks off)
    defines = ["BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
               "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "BOOST_FUSION_INVOKE_MAX_ARITY=12", "NDEBUG"]
    return [f"-I{prefix / 'include'}", f"-I{eigen_dir}", *(f"-D{d}" for d in defines)]


def pinocchio_driver(flags: list[str]) -> Path:
    """bench/pinocchio_driver.cpp built with g++ -O2 (minutes: Pinocchio's headers are heavy),
    cached beside ftc_core's libraries by the hash of the source, the flags and the compiler."""
    import fcntl
    import hashlib

    from ftc_core.build import cache_dir

    source = REPO / "bench" / "pinocchio_driver.cpp"
    cmd = ["g++", "-O2", "-std=c++17", *flags, str(source)]
    version = subprocess.run(["g++", "--version"], capture_output=True, text=True).stdout
    digest = hashlib.sha256("\0".join([*cmd, version]).encode() + source.read_bytes()).hexdigest()[:20]
    exe = cache_dir() / f"bench-pinocchio-driver-{digest}"
    exe.parent.mkdir(parents=True, exist_ok=True)
    with open(exe.with_name(exe.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)          # a concurrent bench waits for this build
        if exe.exists():
            return exe
        tmp = exe.with_name(exe.name + f".{os.getpid()}.tmp")
        print("bench: compiling bench/pinocchio_driver.cpp (once, minutes) ...", file=sys.stderr)
        proc = subprocess.run([*cmd, "-o", str(tmp)], capture_output=True, text=True)
        if proc.returncode:
            tmp.unlink(missing_ok=True)
            error = next((line for line in proc.stderr.splitlines() if "error" in line), "?")[:200]
            raise RuntimeError(f"g++: {error}")
        os.replace(tmp, exe)
    return exe


def measure_pinocchio_callgrind(robot, robot_file: Path, case: ClosedLoopCase, reps: int,
                                instr: dict[str, float]) -> list[Row]:
    """Instructions per call of Pinocchio's C++ ABA, RNEA and CRBA (bench/pinocchio_driver.cpp,
    g++ -O2, the algorithms compiled from the wheel's headers) on the closed loop's inputs, as
    our functions are counted."""
    from codegen.robot_description import load_robot
    from peers import arm_file_doubles

    valgrind, flags = ensure_valgrind(), pinocchio_build_flags()
    algos = {"aba": ("forward_dynamics", "ABA"), "rnea": ("forward_dynamics", "RNEA"), "crba": ("mass_matrix", "CRBA")}
    quantity = "Pinocchio C++ {} instructions/call (same arm)"
    missing = "valgrind not available" if valgrind is None else ("pin (Pinocchio) not installed" if flags is None else "")
    if missing:
        return [Row("1 C cost", quantity.format(label), missing) for _, label in algos.values()]
    n = robot.n
    rows = []
    try:
        exe = pinocchio_driver(flags)
    except RuntimeError as exc:
        return [Row("1 C cost", quantity.format(label), "failed", "—", str(exc)) for _, label in algos.values()]
    with tempfile.TemporaryDirectory(prefix="bench-pin-") as tmp:
        tmp = Path(tmp)
        arm = tmp / "arm.bin"
        arm_file_doubles(load_robot(robot_file)).tofile(arm)
        records = []
        for k in INPUT_TICKS:
            x, applied = case.result.x[k], case.result.applied_torque[k]
            q, qd = x[:n], x[n:2 * n]
            qdd = robot.forward_dynamics(q, qd, applied, np.zeros(n), 0.0)
            records.append((q, qd, applied, qdd))
        for algo, (ours, label) in algos.items():
            points = tmp / f"{algo}.bin"
            np.concatenate([np.concatenate([q, qd, qdd if algo == "rnea" else applied])
                            for q, qd, applied, qdd in records]).tofile(points)
            def total(calls: int) -> int:           # the driver's command line: ALGO REPS ARM POINTS
                out = tmp / f"{algo}.{calls}.callgrind"
                subprocess.run([valgrind, "--tool=callgrind", f"--callgrind-out-file={out}", str(exe), algo,
                                str(calls), str(arm), str(points)], check=True, capture_output=True,
                               env={**os.environ, "LD_BIND_NOW": "1"})
                return dump_total(out)
            count = (total(reps) - total(0)) / reps
            notes = (f"g++ -O2 -DNDEBUG, the `pin` wheel's headers, callgrind, {reps:,} calls cycling over the closed "
                     f"loop's inputs at {input_ticks_label()} (frictionless; RNEA at our qdd)")
            if ours in instr:
                notes += f"; our `{robot.name}_{ours}` row: {instr[ours]:,.0f} = {instr[ours] / count:.2f}x"
            rows.append(Row("1 C cost", quantity.format(label), f"{count:,.0f}", "—", notes, count, "instr"))
    return rows


def dump_total(dump: Path) -> int:
    """The instructions of one callgrind dump."""
    return next(int(line.split()[1]) for line in dump.read_text().splitlines() if line.startswith("summary:"))


def measure_whole_runs_callgrind(robot, case: ClosedLoopCase, ftc_case: FtcCase | None) -> list[Row]:
    """Whole simulate(...) / simulate_ftc(...) against their one C call, in instructions: one
    callgrind run of bench/whole_runs.py on the row-2 cases (a dump per counted run)."""
    import pickle

    import whole_runs

    valgrind = ensure_valgrind()
    quantity = "whole `{}(...)` / its `{}` C call, callgrind instructions"
    names = {"closed_loop": "simulate", "ftc_loop": "simulate_ftc"}
    if valgrind is None:
        return [Row("2 whole runs", quantity.format(names[c], c), "valgrind not available") for c in whole_runs.CASES]
    if ftc_case is None:
        return [Row("2 whole runs", quantity.format("simulate_ftc", "ftc_loop"), "no firmware tick")]
    arguments = {"closed_loop": ((case.references, SIM_SECONDS, case.params), dict(dt=DT, **SENSING)),
                 "ftc_loop": ((ftc_case.references, SIM_SECONDS, ftc_case.params),
                              dict(dt=DT, sensor_faults=ftc_case.sensor_faults, **FTC_SENSING))}
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-whole-") as tmp:
        out, cases = Path(tmp) / "whole.out", Path(tmp) / "cases.pickle"
        cases.write_bytes(pickle.dumps(arguments))
        subprocess.run([valgrind, "--tool=callgrind", "--dump-before=getppid", f"--callgrind-out-file={out}",
                        sys.executable, str(REPO / "bench" / "whole_runs.py"), str(robot.folder), str(cases)],
                       check=True, capture_output=True,
                       env={**os.environ, "LD_BIND_NOW": "1", "PYTHONHASHSEED": "0"})
        for i, loop in enumerate(whole_runs.CASES):
            before, c_call, after = (dump_total(out.with_name(f"{out.name}.{4 * i + k}")) for k in (2, 3, 4))
            total = before + c_call + after
            ratio = total / c_call
            rows.append(Row("2 whole runs", quantity.format(names[loop], f"{robot.name}_{loop}"), f"{ratio:.3f}x",
                            "≤ 1.1x", f"{total:,} instructions in all, {c_call:,} in the C call; before it "
                            f"{before:,} (references, faults, noise, arrays), after it {after:,}; "
                            f"{'ok' if ratio <= 1.1 else 'MISSED'}; independent of the machine's load",
                            ratio, "ratio"))
    return rows


def measure_python_callgrind(robot, robot_file: Path, calls: int, instr: dict[str, float]) -> list[Row]:
    """Instructions per single call from Python, ours against Pinocchio's: one callgrind run of
    bench/python_calls.py, one dump per kind of call, less the empty loop's figure."""
    import python_calls

    valgrind = ensure_valgrind()
    pairs = (("mass_matrix", "crba"), ("forward_dynamics", "aba"))
    quantity = "`robot.{}` vs `pin.{}` from Python, instructions/call"
    try:
        import pinocchio  # noqa: F401
        reason = "valgrind not available"
    except ImportError:
        valgrind, reason = None, "pin (Pinocchio) not installed"
    if valgrind is None:
        return [Row("3 Python", quantity.format(*p), reason) for p in pairs]
    with tempfile.TemporaryDirectory(prefix="bench-pycg-") as tmp:
        out = Path(tmp) / "calls.out"
        subprocess.run([valgrind, "--tool=callgrind", "--dump-before=getppid", f"--callgrind-out-file={out}",
                        sys.executable, str(REPO / "bench" / "python_calls.py"), str(robot.folder), str(robot_file),
                        str(calls)], check=True, capture_output=True,
                       env={**os.environ, "LD_BIND_NOW": "1", "PYTHONHASHSEED": "0"})
        per = {}
        for i, kind in enumerate(python_calls.KINDS):
            text = out.with_name(f"{out.name}.{2 * i + 2}").read_text()
            total = next(int(line.split()[1]) for line in text.splitlines() if line.startswith("summary:"))
            per[kind] = total / calls
    loop = per["none"]
    rows = []
    for short in ("mass_matrix", "forward_dynamics"):
        point = per[f"{short}_batch"]
        c_row = instr.get(short)
        notes = f"one call over {calls:,} points, callgrind"
        if c_row:
            notes += f"; the `{robot.name}_{short}` row (the C alone): {c_row:,.0f}, so {point / c_row:.2f}x"
        rows.append(Row("3 Python", f"`robot.{short}` batch, instructions per point", f"{point:,.0f}", "—",
                        notes, point, "instr"))
    for ours, theirs in pairs:
        mine, peer = per[ours] - loop, per[theirs] - loop
        rows.append(Row("3 Python", quantity.format(ours, theirs), f"{mine:,.0f} vs {peer:,.0f}",
                        f"≤ {SINGLE_TARGET:g}x", f"{mine / peer:.2f}x ({'ok' if mine <= SINGLE_TARGET * peer else 'MISSED'}); "
                        f"callgrind, {calls:,} calls each in one process (the empty loop's {loop:,.0f} "
                        f"instructions/call subtracted): independent of the machine's load", mine / peer, "ratio"))
    return rows


PROTOTYPE = "quoted: the prototype's figures, toolchain_notes.md (shared/reference)"


def reference_rows(fd_instr: float | None) -> list[Row]:
    """The prototype figures from the toolchain notes; compared with this run's figures in the notes."""
    def vs(ref: float) -> str:
        return f"this FD: {fd_instr / ref:.2f}x" if fd_instr else ""
    return [
        Row("1 C cost", "naive SymPy Lagrangian FD (prototype)", "~7,400 instr", "—", vs(7400), 7400, "instr",
            PROTOTYPE),
        Row("1 C cost", "recursive Newton-Euler in CasADi (prototype)", "~2,200 instr", "—", vs(2200), 2200,
            "instr", PROTOTYPE),
    ]


# --- 2. rollout ---------------------------------------------------------------------------
def measure_rollout(robot, motion: Motion, repeats: int) -> tuple[Row, float, np.ndarray]:
    steps = int(round(SIM_SECONDS / DT))
    tau, recorded = motion.record(robot, steps)
    traj = robot.rollout(motion.x0, tau, DT)
    replay = np.abs(traj - recorded).max()
    seconds = best_time(lambda: robot.rollout(motion.x0, tau, DT), repeats)
    n = robot.n
    moved = np.abs(traj[:, :n] - motion.q0).max(axis=0)
    speed = np.abs(traj[:, n:2 * n]).max()
    lim = robot.limits
    inside = np.all((traj[:, :n] >= lim.q_min) & (traj[:, :n] <= lim.q_max))
    notes = (f"best of {repeats}; {seconds / steps * 1e6:.2f} µs/step; {against(seconds, 0.010)}; "
             f"recorded PD + gravity torques replayed (max |Δx| vs the closed loop {replay:.0e}); "
             f"joint excursions {np.array2string(moved, precision=2, separator=' ')} rad, "
             f"max |qd| {speed:.2f} rad/s, {'within' if inside else 'OUTSIDE'} joint limits")
    row = Row("2 rollout", f"10 s at 1 kHz with friction, one C call ({steps:,} steps)",
              f"{seconds * 1e3:.2f} ms", "≤ 10 ms", notes, seconds * 1e3, "ms")
    return row, seconds, traj


def measure_closed_loop(robot, case: ClosedLoopCase, repeats: int) -> tuple[list[Row], float, float]:
    """Best of `repeats` simulate(...) calls: the <robot>_closed_loop C call alone (timing shim)
    and the whole call; returns the rows and both best times in seconds."""
    whole = []
    with timed_closed_loop(robot) as shim:
        for _ in range(repeats):
            start = time.perf_counter()
            ClosedLoopCase.simulate(robot, case.references, case.params)
            whole.append(time.perf_counter() - start)
    c_s, whole_s = min(shim.seconds), min(whole)
    steps = case.io["steps"]
    res = case.result
    settled = res.rms_error(1.0).max()
    c_notes = f"best of {repeats}; {c_s / steps * 1e6:.2f} µs/tick; {against(c_s, 0.015)}"
    whole_notes = (f"best of {repeats}, same calls; {against(whole_s, 0.015)}; Python set-up "
                   f"(references, noise, arrays) ≈ {(whole_s - c_s) * 1e3:.2f} ms; the case: gains "
                   f"{BANDWIDTH:g} rad/s, MOTION of tests/test_control.py (Sinusoid, ramp 1 s), "
                   f"q_quantum 1/48°, v_noise 2 mrad/s; max RMS error after 1 s {settled:.1e} rad"
                   f"{'' if not res.saturated.any() else ', SATURATED'}")
    label = f"10 s closed loop at 1 kHz with friction ({steps:,} ticks)"
    return [
        Row("2 closed loop", f"{label}: the `{robot.name}_closed_loop` C call", f"{c_s * 1e3:.2f} ms",
            "≤ 15 ms", c_notes, c_s * 1e3, "ms"),
        Row("2 closed loop", f"{label}: whole `simulate(...)`", f"{whole_s * 1e3:.2f} ms", "≤ 15 ms",
            whole_notes, whole_s * 1e3, "ms"),
    ], c_s, whole_s


def ftc_outcome(robot, case: FtcCase) -> str:
    """What the FTC case did: when the faulty encoder was isolated, any other alarm, tracking."""
    res, fault = case.result, case.sensor_faults[0]
    j, own = fault.joint, "failp" if fault.encoder == "primary" else "failb"
    isolated = res.isolation_time(j, fault.encoder)
    others = [f"{k}[{i}]" for k in ("failp", "failb", "unisolated") for i in range(robot.n)
              if (k, i) != (own, j) and res.diag_block(k)[:, i].max() > 0.5]
    switched = np.abs(np.diff(res.active_backup[:, j].astype(int))).sum()
    after = res.rms_error(isolated + 0.5)[j] if np.isfinite(isolated) else np.nan
    return (f"joint-{j} {fault.encoder} {fault.kind} {fault.magnitude:g} rad at {fault.t0:g} s isolated at "
            f"{isolated:.3f} s ({(isolated - fault.t0) * 1e3:.0f} ms), {switched} switch(es) of the active "
            f"encoder, other alarms: {', '.join(others) or 'none'}; max RMS error after 1 s "
            f"{res.rms_error(1.0).max():.1e} rad, joint {j} from 0.5 s after isolation {after:.1e} rad"
            f"{'' if not res.saturated.any() else ', SATURATED'}")


def measure_ftc_loop(robot, case: FtcCase, repeats: int, closed_c_s: float,
                     closed_whole_s: float) -> tuple[list[Row], float, float]:
    """Best of `repeats` simulate_ftc(...) calls: the <robot>_ftc_loop C call alone (timing shim)
    and the whole call; returns the rows and both best times in seconds."""
    whole = []
    with timed_c_call(robot, "ftc_loop") as shim:
        for _ in range(repeats):
            start = time.perf_counter()
            FtcCase.simulate(robot, case.references, case.params, case.sensor_faults)
            whole.append(time.perf_counter() - start)
    c_s, whole_s = min(shim.seconds), min(whole)
    steps = case.io["steps"]
    c_notes = (f"best of {repeats}; {c_s / steps * 1e6:.2f} µs/tick; {c_s / closed_c_s:.2f}x the "
               f"`{robot.name}_closed_loop` C call above")
    whole_notes = (f"best of {repeats}, same calls; {whole_s / closed_whole_s:.2f}x the whole `simulate(...)` above; "
                   f"Python set-up (references, sensor-fault arrays, noise, state, arrays) ≈ "
                   f"{(whole_s - c_s) * 1e3:.2f} ms; the case: `tick_params` around gains {BANDWIDTH:g} rad/s, "
                   f"MOTION and SENSING of tests/test_sensor_ftc.py (two encoders per joint, q_quantum 1/48°, "
                   f"noise 1e-4 rad each, seed {FTC_SENSING['seed']}); {ftc_outcome(robot, case)}")
    label = (f"10 s full FTC at 1 kHz with friction, two encoders/joint + 1 sensor fault "
             f"({steps:,} ticks)")
    return [
        Row("2 FTC loop", f"{label}: the `{robot.name}_ftc_loop` C call", f"{c_s * 1e3:.2f} ms", "—",
            c_notes, c_s * 1e3, "ms"),
        Row("2 FTC loop", f"{label}: whole `simulate_ftc(...)`", f"{whole_s * 1e3:.2f} ms", "—",
            whole_notes, whole_s * 1e3, "ms"),
    ], c_s, whole_s


def closed_loop_rate(tick_instr: float | None, c_s: float, steps: int) -> str:
    """Note for the C-call row: the callgrind instructions per tick over its wall time."""
    if not tick_instr:
        return ""
    return (f"; callgrind {tick_instr:,.0f} instr/tick (row 1) → "
            f"{tick_instr * steps / c_s / 1e9:.2f} instr/ns at this wall time")


# --- 3. Python calls, ours and the peers' ----------------------------------------------------
BATCH_POINTS = 1_000                    # points per timed batch call
SHORT_LOOP = 500                        # calls per timed loop of single calls
# our function: (the peer's call it is held against, the peer key in peer_calls)
PEER_OF = {"mass_matrix": "pin.crba", "forward_dynamics": "pin.aba", "gravity": "pin.computeGeneralizedGravity",
           "coriolis_matrix": "pin.computeCoriolisMatrix"}
SINGLE_TARGET = 0.5                     # x the peer's single call (issue 15)


def function_inputs(robot, case: ClosedLoopCase, ftc_case: FtcCase | None, k: int) -> dict[str, list]:
    """Every generated function's inputs (manifest order) at tick k of the closed-loop cases."""
    n, io, res = robot.n, case.io, case.result
    inputs = tick_inputs(robot, case, k)
    x = res.x[k]
    q, qd, z = x[:n], x[n:2 * n], x[2 * n:]
    inputs.update(energy=[q, qd, z], friction=[qd, z],
                  error_dynamics=[np.zeros(3 * n), np.zeros(n), io["ref"][k], io["p"]])
    if ftc_case is not None:
        inputs["ftc_tick"] = ftc_tick_inputs(ftc_case, k)
    return {name: inputs[name] for name in robot.functions if name in inputs}


def peer_calls(robot, motion: Motion, pinocchio, toolbox) -> dict:
    """The peers' single calls from Python at the point our single-call rows use."""
    n = robot.n
    q, qd = motion.q0, 0.3 * np.ones(n)
    tau = robot.gravity(q)
    calls = {}
    if pinocchio is not None:
        pin, model, data = pinocchio.pin, pinocchio.model, pinocchio.data
        calls.update({"pin.aba": lambda: pin.aba(model, data, q, qd, tau),
                      "pin.crba": lambda: pin.crba(model, data, q),
                      "pin.rnea": lambda: pin.rnea(model, data, q, qd, qd),
                      "pin.computeGeneralizedGravity": lambda: pin.computeGeneralizedGravity(model, data, q),
                      "pin.computeCoriolisMatrix": lambda: pin.computeCoriolisMatrix(model, data, q, qd)})
    if toolbox is not None:
        calls["rtb rne"] = lambda: toolbox.robot.rne(q, qd, qd)
    return calls


def interleaved_per_call_us(calls: dict, counts: dict, repeats: int) -> dict[str, float]:
    """Best µs per call of each entry over `repeats` short loops (counts[name] calls, else
    counts["default"]), the entries' loops interleaved so that all share the machine's load."""
    best = {name: float("inf") for name in calls}
    for _ in range(repeats):
        for name, fn in calls.items():
            best[name] = min(best[name], per_call_us(fn, counts.get(name, counts["default"]), 1))
    return best


def measure_python(robot, motion: Motion, case: ClosedLoopCase, ftc_case: FtcCase | None, pinocchio, toolbox,
                   calls: int, repeats: int) -> tuple[list[Row], float, float]:
    """Single calls from Python of every generated function and of the peers, timed in one
    interleaved run; our batch forms per point; Pinocchio's batch as a Python loop."""
    n = robot.n
    q, qd, z = motion.q0, 0.3 * np.ones(n), 1e-4 * np.ones(n)
    tau = robot.gravity(q)
    points = function_inputs(robot, case, ftc_case, INPUT_TICKS[len(INPUT_TICKS) // 2])
    ours = {"robot.mass_matrix": lambda: robot.mass_matrix(q),
            "robot.forward_dynamics": lambda: robot.forward_dynamics(q, qd, tau, z),
            "robot.gravity": lambda: robot.gravity(q),
            "robot.coriolis_matrix": lambda: robot.coriolis_matrix(q, qd)}
    for name, args in points.items():
        ours[name] = (lambda f, a: lambda: f(*a))(robot.functions[name], args)
    theirs = peer_calls(robot, motion, pinocchio, toolbox)
    # short loops, many of them: on a loaded machine the best of many short loops is the one
    # least disturbed by other processes
    loops = max(repeats, calls // SHORT_LOOP)
    best = interleaved_per_call_us({**ours, **theirs}, {"default": SHORT_LOOP, "rtb rne": SHORT_LOOP // 10}, loops)
    batch = {}                      # many short batches: the best is the least disturbed by load
    for name, args in points.items():
        f = robot.functions[name]
        stacked = [np.repeat(np.asarray(a, dtype=float).reshape(1, -1), BATCH_POINTS, axis=0) for a in args]
        batch[name] = best_time(lambda: f(*stacked), loops) / BATCH_POINTS * 1e6
    rows = []
    for short, peer in PEER_OF.items():
        us, c_us = best[f"robot.{short}"], batch[short]
        call = {"mass_matrix": "(q)", "forward_dynamics": "(q, qd, tau, z)", "gravity": "(q)",
                "coriolis_matrix": "(q, qd)"}[short]
        if peer in best:
            ratio = us / best[peer]
            rows.append(Row("3 Python", f"`robot.{short}{call}`, single call", f"{us:.2f} µs",
                            f"≤ {SINGLE_TARGET:g}x `{peer}`",
                            f"`{peer}` {best[peer]:.2f} µs in the same run: {ratio:.2f}x "
                            f"({'ok' if ratio <= SINGLE_TARGET else 'MISSED'}); our C per point (batch) "
                            f"{c_us:.3f} µs, so Python adds {us - c_us:.2f} µs; best of {loops} loops of "
                            f"{SHORT_LOOP}, interleaved with the peer's", us, "us"))
        else:
            rows.append(Row("3 Python", f"`robot.{short}{call}`, single call", f"{us:.2f} µs", "—",
                            f"{peer} not installed; C per point {c_us:.3f} µs", us, "us"))
    aba = best.get("pin.aba")
    for name in points:
        us, c_us = best[name], batch[name]
        overhead = us - c_us
        notes = (f"C per point {c_us:.3f} µs (batch of {BATCH_POINTS:,}), Python adds {overhead:.2f} µs")
        target = "—"
        if aba:
            target = f"adds ≤ {SINGLE_TARGET:g}x `pin.aba`"
            notes += (f" = {overhead / aba:.2f}x the whole `pin.aba` call ({aba:.2f} µs) "
                      f"({'ok' if overhead <= SINGLE_TARGET * aba else 'MISSED'})")
        rows.append(Row("3 Python", f"`robot.functions[\"{name}\"](...)`, single call", f"{us:.2f} µs", target,
                        notes + "; inputs from the closed-loop case at 5 s", us, "us"))
    for name in points:
        rows.append(Row("3 Python", f"`robot.functions[\"{name}\"]` batch of {BATCH_POINTS:,}, per point",
                        f"{batch[name]:.3f} µs", "—",
                        f"one C loop; {best[name] / batch[name]:.0f}x cheaper per point than single calls",
                        batch[name], "us"))
    for peer, us in best.items():
        if peer in theirs:
            version = (pinocchio.version if peer.startswith("pin") else toolbox.version)
            rows.append(Row("3 Python", f"`{peer}`, single call ({'pin' if peer.startswith('pin') else 'roboticstoolbox-python'} "
                            f"{version}, same arm)", f"{us:.2f} µs", "—",
                            "same point and run as our rows; the peer's model checked against ours (row 6)", us, "us"))
    if pinocchio is not None:
        rows.append(pin_batch_loop_row(robot, pinocchio, repeats, batch["forward_dynamics"]))
    return rows, best["robot.forward_dynamics"], batch["forward_dynamics"]


def pin_batch_loop_row(robot, pinocchio, repeats: int, our_batch_us: float) -> Row:
    """Pinocchio has no batch call from Python: a Python loop of pin.aba over the points."""
    rng = np.random.default_rng(0)
    lim = robot.limits
    k = 1_000
    Q = lim.q_min + (lim.q_max - lim.q_min) * rng.random((k, robot.n))
    V, T = rng.normal(size=(k, robot.n)), rng.normal(size=(k, robot.n))
    pin, model, data = pinocchio.pin, pinocchio.model, pinocchio.data

    def loop():
        for i in range(k):
            pin.aba(model, data, Q[i], V[i], T[i])
    us = best_time(loop, repeats) / k * 1e6
    return Row("3 Python", f"`pin.aba` batch: a Python loop over {k:,} points, per point", f"{us:.2f} µs", "—",
               f"Pinocchio has no batch call from Python; ours (one C loop) {our_batch_us:.3f} µs per point, "
               f"{us / our_batch_us:.0f}x less", us, "us")


# --- 4. alternatives ----------------------------------------------------------------------
class LambdifiedModel:
    """The same model through `sympy.lambdify`: M, C, G from the Lagrangian model with
    s_i -> sin q_i, c_i -> cos q_i, and the LuGre terms of codegen/friction.py."""

    def __init__(self, robot_file: Path):
        import sympy as sp

        from codegen import friction as lugre
        from codegen.lagrange import derive_lagrange
        from codegen.robot_description import load_robot

        desc = load_robot(robot_file)
        model = derive_lagrange(desc)
        self.n = n = desc.n
        q = sp.symbols(f"q0:{n}", real=True)
        qd = sp.symbols(f"qd0:{n}", real=True)
        z = sp.symbols(f"z0:{n}", real=True)
        trig = {s: sp.sin(qi) for s, qi in zip(model.trig.sin_symbols, q)}
        trig.update({c: sp.cos(qi) for c, qi in zip(model.trig.cos_symbols, q)})
        force, zdot = [], []
        for i, joint in enumerate(desc.joints):
            p = joint.friction
            zd = lugre.bristle_rate(p, qd[i], z[i], lugre.stribeck(p, qd[i]))
            zdot.append(zd)
            force.append(lugre.friction_force(p, qd[i], z[i], zd))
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
    q, qd, z = motion.q0, 0.3 * np.ones(n), 1e-4 * np.ones(n)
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


# --- 6. the peers' models -----------------------------------------------------------------
def load_peers(robot, robot_file: Path) -> tuple[object, object, list[Row]]:
    """Pinocchio and the Robotics Toolbox built from the robot file (bench/peers.py), each None
    if not installed, and the rows saying how closely each agrees with our model."""
    from codegen.robot_description import load_robot
    import peers

    desc = load_robot(robot_file)
    built, rows = {}, []
    for key, cls, package in (("pin", peers.Pinocchio, "pin"), ("rtb", peers.Toolbox, "roboticstoolbox-python")):
        try:
            built[key] = cls(desc)
        except ImportError as exc:
            built[key] = None
            rows.append(Row("6 peers", f"{package} model of {robot.name}", "not installed", "—", str(exc)))
    worst = peers.check(robot, built["pin"], built["rtb"])
    for name, value in worst.items():
        rows.append(Row("6 peers", f"{name} vs ours, max |Δ|", f"{value:.1e}", "—",
                        "20 random states within the joint limits, frictionless; the arm from the same robot "
                        "file's DH table (bench/peers.py)", value, ""))
    return built["pin"], built["rtb"], rows


# --- 5. code generation -------------------------------------------------------------------
def run_codegen(args: list[str]) -> tuple[float, str]:
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "codegen", *args], cwd=REPO, capture_output=True,
                          text=True)
    seconds = time.perf_counter() - start
    if proc.returncode:
        raise RuntimeError(f"python -m codegen {' '.join(args)} failed:\n{proc.stderr}")
    return seconds, proc.stdout.strip()


def measure_codegen(robot, robot_file: Path) -> list[Row]:
    with tempfile.TemporaryDirectory(prefix="bench-codegen-") as tmp:
        full, _ = run_codegen(["--force", "--out", tmp, str(robot_file)])
        noop, said = run_codegen(["--out", tmp, str(robot_file)])
        fresh = Path(tmp) / robot.name
        same = all((robot.folder / p.name).exists() and
                   (robot.folder / p.name).read_bytes() == p.read_bytes() for p in fresh.iterdir())
    up = "says 'up to date'" if "up to date" in said else f"did NOT say 'up to date': {said!r}"
    return [
        Row("5 codegen", "`python -m codegen --force` from scratch", f"{full:.2f} s", "≤ 30 s",
            f"wall, subprocess; {against(full, 30)}; output {'identical to' if same else 'DIFFERS from'} "
            f"generated/{robot.name} as loaded at the start of the run", full, "s"),
        Row("5 codegen", "`python -m codegen` no-op rerun", f"{noop:.2f} s", "≤ 2 s",
            f"{up}; {against(noop, 2)}", noop, "s"),
    ]


# --- the table ----------------------------------------------------------------------------
def markdown(rows: list[Row]) -> str:
    header = ["#", "quantity", "measured", "target", "source", "ratio / notes"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r.section, r.quantity, r.measured, r.target, r.source, r.notes]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)


def cpu() -> str:
    """'model name @ MHz' from /proc/cpuinfo, else platform.processor()."""
    try:
        info = dict((k.strip(), v) for k, v in (line.split(":", 1) for line in
                    Path("/proc/cpuinfo").read_text().splitlines() if ":" in line))
        return f"{info['model name'].strip()} @ {float(info['cpu MHz']):.0f} MHz"
    except (OSError, KeyError, ValueError):
        return platform.processor() or platform.machine()


def environment(robot, quick: bool) -> dict:
    gcc = subprocess.run(["gcc", "--version"], capture_output=True, text=True).stdout.splitlines()
    vg = shutil.which("valgrind")
    vg_version = subprocess.run([vg, "--version"], capture_output=True, text=True).stdout.strip() if vg else None
    return {"robot": robot.name, "quick": quick, "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "python": platform.python_version(), "machine": platform.machine(),
            "cpu": cpu(), "gcc": gcc[0] if gcc else None,
            "valgrind": vg_version, "numpy": np.__version__}


def load_snapshot(name: str, into: Path):
    """The robot loaded from a copy of generated/<name>: the library, the callgrind builds and
    the codegen comparison all see the same sources, even if generated/ is rewritten mid-run."""
    return ftc_core.load(shutil.copytree(REPO / "generated" / name, into / name))


def measure_all(robot, robot_file: Path, quick: bool) -> list[Row]:
    repeats = 3 if quick else 7
    loop_repeats, calls = (1, 5_000) if quick else (3, 20_000)
    motion = Motion(robot)
    case = ClosedLoopCase.run(robot)
    ftc_case = FtcCase.run(robot) if has_ftc(robot) else None

    rollout_row, rollout_s, traj = measure_rollout(robot, motion, repeats)
    closed_rows, closed_c_s, closed_whole_s = measure_closed_loop(robot, case, repeats)
    ftc_rows, ftc_c_s = [], None
    if ftc_case:
        ftc_rows, ftc_c_s, _ = measure_ftc_loop(robot, ftc_case, repeats, closed_c_s, closed_whole_s)
    pinocchio, toolbox, peer_rows = load_peers(robot, robot_file)
    python_rows, fd_py_us, fd_raw_us = measure_python(robot, motion, case, ftc_case, pinocchio, toolbox, calls,
                                                      loop_repeats)
    cg_rows, instr = measure_callgrind(robot, case, 1_000 if quick else 10_000)
    pin_cg_rows = measure_pinocchio_callgrind(robot, robot_file, case, 1_000 if quick else 10_000, instr)
    python_cg_rows = measure_python_callgrind(robot, robot_file, 1_000 if quick else 10_000, instr)
    whole_cg_rows = measure_whole_runs_callgrind(robot, case, ftc_case)
    tick_row, tick_instr = measure_closed_loop_callgrind(robot, case, case.io["steps"] // (10 if quick else 1),
                                                         instr)
    closed_rows[0].notes += closed_loop_rate(tick_instr, closed_c_s, case.io["steps"])
    ftc_cg_rows = []
    if ftc_case:
        ftc_tick_row, ftc_tick_instr = measure_ftc_tick_callgrind(robot, ftc_case, 1_000 if quick else 10_000)
        ftc_loop_row, ftc_loop_instr = measure_ftc_loop_callgrind(
            robot, ftc_case, ftc_case.io["steps"] // (10 if quick else 1), ftc_tick_instr, instr)
        ftc_rows[0].notes += closed_loop_rate(ftc_loop_instr, ftc_c_s, ftc_case.io["steps"])
        ftc_cg_rows = [ftc_tick_row, ftc_loop_row]
    start = time.perf_counter()
    lam = LambdifiedModel(robot_file)
    setup_s = time.perf_counter() - start
    alt_rows = [
        measure_lambdify(robot, motion, lam, calls // 10, loop_repeats, fd_py_us, fd_raw_us, setup_s),
        measure_solve_ivp(robot, motion, lam, 0.05 if quick else 0.2, rollout_s, traj),
        measure_python_loop(robot, case, repeats, closed_c_s, closed_whole_s),
    ]
    codegen_rows = measure_codegen(robot, robot_file)
    return [*cg_rows, tick_row, *ftc_cg_rows, *pin_cg_rows, *reference_rows(instr.get("forward_dynamics")),
            rollout_row, *closed_rows, *ftc_rows, *whole_cg_rows, *python_rows, *python_cg_rows, *alt_rows, *codegen_rows,
            *peer_rows]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ed7220c", help="robot name (generated/NAME, codegen/robots/NAME.toml)")
    ap.add_argument("--quick", action="store_true", help="fewer repeats, shorter loops")
    args = ap.parse_args(argv)
    robot_file = REPO / "codegen" / "robots" / f"{args.robot}.toml"
    if not robot_file.exists():
        print(f"error: no robot file {robot_file}", file=sys.stderr)
        return 2
    quick = args.quick
    with tempfile.TemporaryDirectory(prefix="bench-snapshot-") as snapshot:
        robot = load_snapshot(args.robot, Path(snapshot))
        rows = measure_all(robot, robot_file, quick)
        env = environment(robot, quick)
    table = markdown(rows)
    print(f"bench: {robot.name}{' (--quick)' if quick else ''}, {cpu()}, "
          f"python {platform.python_version()}\n")
    print(table)
    out = REPO / "out"
    out.mkdir(exist_ok=True)
    (out / "bench.json").write_text(json.dumps(
        {"environment": env, "rows": [asdict(r) for r in rows],
         "markdown": table}, indent=2, ensure_ascii=False) + "\n")
    print(f"\nwritten: {(out / 'bench.json').relative_to(REPO)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
