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
   best of 7 of the <robot>_closed_loop C call alone (timed by cases.LoopTimer, through
   whose view, bench/loop_view.py, simulate(...) sees the robot) and of the whole simulate(...) call, from the same 7 calls.
   Full-FTC loop: `simulate_ftc(...)` of 10 s at 1 kHz with friction, tick_params around the
   same gains, MOTION and SENSING of tests/test_sensor_ftc.py (two encoders per joint, 1/48
   degree, 1e-4 rad noise each, seed 3) and one sensor fault (shoulder primary +0.3 rad offset
   at 5 s); best of 7 of the <robot>_ftc_loop C call alone (timed the same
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
See bench/README.md for a row-by-row description.  The modules, one idea each:
table.py (the rows), loop_view.py and cases.py (the motions and the two closed-loop cases), callgrind.py (row 1),
walltime.py (row 2), callgrind_python.py (instructions of what Python adds, rows 2 and 3),
from_python.py (rows 3 and 6), alternatives.py (row 4); code generation (row 5) is timed here.
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from alternatives import LambdifiedModel, measure_lambdify, measure_python_loop, measure_solve_ivp
from callgrind import (measure_callgrind, measure_closed_loop_callgrind, measure_ftc_loop_callgrind,
                       measure_ftc_tick_callgrind, measure_pinocchio_callgrind, reference_rows)
from callgrind_python import measure_python_callgrind, measure_whole_runs_callgrind
from cases import REPO, ClosedLoopCase, FtcCase, Motion
from from_python import load_peers, measure_python
from table import Row, against, markdown
from walltime import closed_loop_rate, measure_closed_loop, measure_ftc_loop, measure_rollout

import ftc_core  # noqa: E402  (cases put the repository first on sys.path)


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


# --- the run ------------------------------------------------------------------------------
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
    ftc_case = FtcCase.run(robot)

    rollout_row, rollout_s, traj = measure_rollout(robot, motion, repeats)
    closed_rows, closed_c_s, closed_whole_s = measure_closed_loop(robot, case, repeats)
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
