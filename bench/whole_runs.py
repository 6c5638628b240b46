"""The bench's two 10 s cases, `simulate(...)` and `simulate_ftc(...)`, for callgrind (bench/run.py).

    valgrind --tool=callgrind --dump-before=getppid python bench/whole_runs.py FOLDER CASES

CASES is a pickle written by bench/run.py: {"closed_loop": (args, kwargs) of simulate,
"ftc_loop": (args, kwargs) of simulate_ftc}, the robot left out (so that this process imports
only what the runs need, not the gain design's python-control and scipy).  Runs each case
once to warm up, then once more with os.getppid() marks around it and around its C call (the
robot's closed_loop / ftc_loop method, shimmed), so that callgrind dumps the counted run in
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

CASES = {"closed_loop": simulate, "ftc_loop": simulate_ftc}   # the C loop each run calls, in dump order


def main(folder: str, cases: str) -> None:
    robot = ftc_core.load(folder)
    arguments = pickle.loads(Path(cases).read_bytes())
    mark = os.getppid
    for loop, run in CASES.items():
        args, kwargs = arguments[loop]
        run(robot, *args, **kwargs)
        mark()
        c_call = getattr(robot, loop)
        setattr(robot, loop, lambda io: (mark(), c_call(io), mark())[1])
        run(robot, *args, **kwargs)
        delattr(robot, loop)
        mark()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
