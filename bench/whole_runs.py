"""The bench's two 10 s cases, `simulate(...)` and `simulate_ftc(...)`, for callgrind (bench/run.py).

    valgrind --tool=callgrind --dump-before=getppid python bench/whole_runs.py FOLDER CASES

CASES is a pickle written by bench/run.py: {"closed_loop": (args, kwargs) of simulate,
"ftc_loop": (args, kwargs) of simulate_ftc}, the robot left out (so that this process imports
only what the runs need, not the gain design's python-control and scipy).  Runs each case
once to warm up, then once more with os.getppid() marks around it and around its C call (the robot
seen through a LoopView), so that callgrind dumps the counted run in
three files: the Python before the C call, the C call, the Python after it.  Case i's are
dumps 4i + 2, 4i + 3 and 4i + 4 (4i + 1 holds the set-up and the warm-up).  Their sum over
the middle one is what the whole call costs against its C call, whatever the machine's load.
"""
from __future__ import annotations

import os
import pickle
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import ftc_core  # noqa: E402
from ftc_core.simulate import simulate, simulate_ftc  # noqa: E402
from loop_view import LoopView  # noqa: E402

CASES = {"closed_loop": simulate, "ftc_loop": simulate_ftc}   # the C loop each run calls, in dump order


def unmarked(c_call, io) -> int:
    return c_call(io)


def marked(c_call, io) -> int:
    """c_call(io) between two marks (a LoopView's `around`)."""
    os.getppid()
    status = c_call(io)
    os.getppid()
    return status


def main(folder: str, cases: str) -> None:
    robot = LoopView(ftc_core.load(folder), unmarked)
    arguments = pickle.loads(Path(cases).read_bytes())
    for loop, run in CASES.items():
        args, kwargs = arguments[loop]
        run(robot, *args, **kwargs)
        os.getppid()
        robot.around = marked
        result = run(robot, *args, **kwargs)
        robot.around = unmarked
        os.getppid()
        del result            # freed after the mark, as bench/walltime.py frees it off the clock


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
