"""Issue 13's Panda figures in one run, without `make bench`: the 7-DoF Franka Panda of
example-robot-data (to panda_link8) generated into a temporary folder, then
  - codegen wall time (`python -m codegen URDF --tip panda_link8 --out TMP`),
  - the generated C's size, per file and in all (.c and .h),
  - the first ftc_core.load() compile (the cache pointed at an empty folder),
  - callgrind instructions per call (gcc -O2, bench/count_driver.c, as `make bench` row 1) of
    forward_dynamics and controller_step on the closed-loop case's inputs and of ftc_tick on
    the full-FTC case's (bench/cases.py).

    .venv/bin/python bench/panda.py [--robot FOLDER] [--keep DIR] [--no-callgrind]

--robot FOLDER measures an already generated folder instead (e.g. generated/ed7220c).
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from importlib.metadata import distribution
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(REPO))

TARGETS = {"size_kib": 400, "codegen_s": 60, "compile_s": 30, "forward_dynamics": 6000,
           "controller_step": 9000, "ftc_tick": 12000}


def panda_urdf() -> Path:
    return Path(distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"))


def generate(out: Path) -> tuple[Path, float]:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "codegen", str(panda_urdf()), "--tip", "panda_link8", "--out", str(out)],
                   check=True, cwd=REPO, capture_output=True)
    return out / "panda", time.perf_counter() - start


def sizes(folder: Path) -> dict[str, int]:
    return {p.name: p.stat().st_size for p in sorted(folder.glob("*.[ch]"))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", type=Path, help="a generated folder to measure instead of a fresh Panda")
    ap.add_argument("--keep", type=Path, help="generate into this folder (kept) instead of a temporary one")
    ap.add_argument("--no-callgrind", action="store_true")
    ap.add_argument("--reps", type=int, default=2000)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="panda-") as tmp:
        tmp = Path(tmp)
        if args.robot:
            folder = Path(shutil.copytree(args.robot, tmp / args.robot.name))
            print(f"measuring a copy of {args.robot}")
        else:
            out = args.keep or tmp / "gen"
            folder, seconds = generate(out)
            print(f"codegen: {seconds:.1f} s wall (target ≤ {TARGETS['codegen_s']} s)")
        table = sizes(folder)
        for name, size in sorted(table.items(), key=lambda kv: -kv[1]):
            print(f"  {size / 1024:8.1f} KiB  {name}")
        total = sum(table.values())
        panda = folder.name == "panda"
        print(f"C size: {total / 1024:.1f} KiB in {len(table)} files"
              + (f" (target ≤ {TARGETS['size_kib']} KiB)" if panda else ""))

        os.environ["FTC_CORE_CACHE"] = str(tmp / "cache")       # a first load compiles
        import ftc_core
        start = time.perf_counter()
        robot = ftc_core.load(folder)
        print(f"first ftc_core.load() with its compile: {time.perf_counter() - start:.1f} s"
              + (f" (target ≤ {TARGETS['compile_s']} s)" if panda else ""))
        if args.no_callgrind:
            return 0
        from callgrind import ensure_valgrind, function_row
        from cases import INPUT_TICKS, ClosedLoopCase, FtcCase, ftc_tick_inputs, tick_inputs

        valgrind = ensure_valgrind()
        case, ftc_case = ClosedLoopCase.run(robot), FtcCase.run(robot)
        points = [tick_inputs(robot, case, k) for k in INPUT_TICKS]
        records = {short: [p[short] for p in points] for short in ("forward_dynamics", "controller_step")}
        records["ftc_tick"] = [ftc_tick_inputs(ftc_case, k) for k in INPUT_TICKS]
        for short, recs in records.items():
            row, count = function_row(valgrind, robot, short, recs, args.reps, tmp, "the bench cases' inputs")
            target = TARGETS.get(short) if panda else None
            shown = f"{count:,.0f}" if count is not None else f"{row.value} ({row.notes})"
            print(f"{short}: {shown} instructions/call (gcc -O2, callgrind, {args.reps} calls)"
                  + (f" (target ≤ {target:,})" if target else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
