"""The bench's two 10 s cases, `simulate(...)` and `simulate_ftc(...)`, for callgrind (bench/run.py).

    valgrind --tool=callgrind --dump-before=getppid python bench/whole_runs.py FOLDER

Runs each case once to warm up, then once between two os.getppid() marks, so that callgrind
dumps one file per counted run (dump 3: simulate, dump 5: simulate_ftc).  In each dump the
inclusive cost of <robot>_closed_loop / <robot>_ftc_loop is the C call, the dump's total the
whole call: their ratio is the Python set-up's share, whatever the machine's load.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import ftc_core  # noqa: E402
import run  # noqa: E402

CASES = ("closed_loop", "ftc_loop")     # the C loop each counted run calls, in dump order


def main(folder: str) -> None:
    robot = ftc_core.load(folder)
    references = run.closed_loop_references(robot)
    params = run.gains_for_bandwidth(robot, run.BANDWIDTH, dt=run.DT)
    tick = run.tick_params(robot, params)
    faults = run.ftc_sensor_faults(robot)
    mark = os.getppid
    for case in (lambda: run.ClosedLoopCase.simulate(robot, references, params),
                 lambda: run.FtcCase.simulate(robot, references, tick, faults)):
        case()
        mark()
        case()
        mark()


if __name__ == "__main__":
    main(sys.argv[1])
