"""Row 2, wall times (time.perf_counter, best of several; they move with the machine's load):
the 10 s rollout in one C call, and the two 10 s closed loops, their C call alone and the
whole `simulate(...)` / `simulate_ftc(...)` call."""
from __future__ import annotations

import time

import numpy as np

from cases import BANDWIDTH, DT, FTC_SENSING, SIM_SECONDS, ClosedLoopCase, FtcCase, LoopTimer, Motion
from table import Row, against


def set_up_note(whole: list[float], c_call: list[float]) -> str:
    """What Python adds to the C call, from the same calls: the smallest whole - C of one call (a
    preemption inflates only its own call's difference), over the best C call."""
    if len(whole) != len(c_call):
        raise RuntimeError(f"{len(c_call)} C calls timed in {len(whole)} runs")
    added = min(w - c for w, c in zip(whole, c_call))
    return (f"Python set-up, least over the calls of whole - C, {added * 1e3:.2f} ms = "
            f"{1 + added / min(c_call):.3f}x the best C call")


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
    """Best of `repeats` simulate(...) calls: the <robot>_closed_loop C call alone (timed by a LoopTimer)
    and the whole call; returns the rows and both best times in seconds.  The clock stops when the
    call returns its result, which is freed after: freeing a run's 5-20 MB of arrays (glibc hands
    them back to the kernel, ~0.8 ms for simulate_ftc's) is the caller's, when it drops the result."""
    whole, timer = [], LoopTimer(robot)
    for _ in range(repeats):
        start = time.perf_counter()
        result = ClosedLoopCase.simulate(timer.view, case.references, case.params)
        whole.append(time.perf_counter() - start)
        del result            # freed off the clock, as a caller keeping the result frees it later
    c_s, whole_s = min(timer.seconds), min(whole)
    steps = case.io["steps"]
    res = case.result
    settled = res.rms_error(1.0).max()
    c_notes = f"best of {repeats}; {c_s / steps * 1e6:.2f} µs/tick; {against(c_s, 0.015)}"
    whole_notes = (f"best of {repeats}, same calls; {against(whole_s, 0.015)}; Python set-up "
                   f"(fault arrays, initial state, parameters, arrays; the C call evaluates the references "
                   f"and draws the noise) ≈ {(whole_s - c_s) * 1e3:.2f} ms; the case: gains "
                   f"{BANDWIDTH:g} rad/s, MOTION of tests/test_control.py (Sinusoid, ramp 1 s), "
                   f"q_quantum 1/48°, v_noise 2 mrad/s; max RMS error after 1 s {settled:.1e} rad"
                   f"{'' if not res.saturated.any() else ', SATURATED'}; {set_up_note(whole, timer.seconds)}")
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
    """Best of `repeats` simulate_ftc(...) calls: the <robot>_ftc_loop C call alone (timed by a LoopTimer)
    and the whole call; returns the rows and both best times in seconds."""
    whole, timer = [], LoopTimer(robot)
    for _ in range(repeats):
        start = time.perf_counter()
        result = FtcCase.simulate(timer.view, case.references, case.params, case.sensor_faults)
        whole.append(time.perf_counter() - start)
        del result            # freed off the clock (see measure_closed_loop)
    c_s, whole_s = min(timer.seconds), min(whole)
    steps = case.io["steps"]
    c_notes = (f"best of {repeats}; {c_s / steps * 1e6:.2f} µs/tick; {c_s / closed_c_s:.2f}x the "
               f"`{robot.name}_closed_loop` C call above")
    whole_notes = (f"best of {repeats}, same calls; {whole_s / closed_whole_s:.2f}x the whole `simulate(...)` above; "
                   f"Python set-up (fault and sensor-fault arrays, initial states, parameters, arrays; the C "
                   f"call evaluates the references and draws the noise) ≈ "
                   f"{(whole_s - c_s) * 1e3:.2f} ms; the case: `tick_params` around gains {BANDWIDTH:g} rad/s, "
                   f"MOTION and SENSING of tests/test_sensor_ftc.py (two encoders per joint, q_quantum 1/48°, "
                   f"noise 1e-4 rad each, seed {FTC_SENSING['seed']}); {ftc_outcome(robot, case)}; "
                   f"{set_up_note(whole, timer.seconds)}")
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


def main(argv: list[str] | None = None) -> int:
    """Only the whole-run rows of section 2 (the closed loop and FTC loop, C call and whole call),
    as bench/run.py measures them, `--rounds` times: a few seconds instead of `make bench`'s minutes."""
    import argparse
    import shutil
    import tempfile
    from pathlib import Path

    import ftc_core
    from cases import REPO, ClosedLoopCase, FtcCase

    ap = argparse.ArgumentParser(description=main.__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ed7220c")
    ap.add_argument("--rounds", type=int, default=3, help="measurements of the rows, each the best of --repeats")
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-walltime-") as tmp:     # a snapshot, as bench/run.py
        robot = ftc_core.load(shutil.copytree(REPO / "generated" / args.robot, Path(tmp) / args.robot))
        case, ftc_case = ClosedLoopCase.run(robot), FtcCase.run(robot)
        for _ in range(args.rounds):
            closed, c_s, whole_s = measure_closed_loop(robot, case, args.repeats)
            ftc, ftc_c_s, ftc_whole_s = measure_ftc_loop(robot, ftc_case, args.repeats, c_s, whole_s)
            print(f"simulate {whole_s / c_s:.3f}x ({c_s * 1e3:.2f} / {whole_s * 1e3:.2f} ms; "
                  f"{closed[1].notes.rsplit('; ', 1)[-1]})\nsimulate_ftc {ftc_whole_s / ftc_c_s:.3f}x "
                  f"({ftc_c_s * 1e3:.2f} / {ftc_whole_s * 1e3:.2f} ms; {ftc[1].notes.rsplit('; ', 1)[-1]})", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
