"""The bench's two 10 s cases, `simulate(...)` and `simulate_ftc(...)`, for callgrind (bench/run.py).

    valgrind --tool=callgrind --dump-before=getppid python bench/whole_runs.py FOLDER CASES

CASES is a pickle written by bench/run.py: {"closed_loop": (args, kwargs) of simulate,
"ftc_loop": (args, kwargs) of simulate_ftc}, the robot left out (so that this process imports
only what the runs need, not the gain design's python-control and scipy).  Runs each case
once to warm up, then once between two os.getppid() marks, so that callgrind dumps one file
per counted run (dump 2: simulate, dump 4: simulate_ftc; the odd ones are the warm-ups).  In each dump the inclusive cost of
<robot>_closed_loop / <robot>_ftc_loop is the C call, the dump's total the whole call: their
ratio is the Python set-up's share, whatever the machine's load.
"""
from __future__ import annotations

import os
import pickle
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import ftc_core  # noqa: E402
from ftc_core.simulate import simulate, simulate_ftc  # noqa: E402

CASES = {"closed_loop": simulate, "ftc_loop": simulate_ftc}   # the C loop each run calls, in dump order


def main(folder: str, cases: str) -> None:
    robot = ftc_core.load(folder)
    arguments = pickle.loads(Path(cases).read_bytes())
    mark = os.getppid
    for loop, run in CASES.items():
        args, kwargs = arguments[loop]
        run(robot, *args, **kwargs)
        mark()
        run(robot, *args, **kwargs)
        mark()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
