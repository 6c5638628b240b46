"""Instructions of what Python adds, under callgrind: the whole `simulate(...)` and
`simulate_ftc(...)` against their one C call (bench/whole_runs.py, row 2), and single calls from
Python, ours against Pinocchio's (bench/python_calls.py, row 3).  Each runs in one callgrind
process that dumps a file per marked stretch (os.getppid() marks, --dump-before=getppid).
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

from callgrind import dump_total, ensure_valgrind
from cases import DT, FTC_SENSING, REPO, SENSING, SIM_SECONDS, ClosedLoopCase, FtcCase
from from_python import SINGLE_TARGET
from table import Row


def measure_whole_runs_callgrind(robot, case: ClosedLoopCase, ftc_case: FtcCase) -> list[Row]:
    """Whole simulate(...) / simulate_ftc(...) against their one C call, in instructions: one
    callgrind run of bench/whole_runs.py on the row-2 cases (a dump per counted run)."""
    import pickle

    import whole_runs

    valgrind = ensure_valgrind()
    quantity = "whole `{}(...)` / its `{}` C call, callgrind instructions"
    names = {"closed_loop": "simulate", "ftc_loop": "simulate_ftc"}
    if valgrind is None:
        return [Row("2 whole runs", quantity.format(names[c], c), "valgrind not available") for c in whole_runs.CASES]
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
                            f"{before:,} (fault arrays, initial states, parameters, arrays; the references and noise are "
                            f"drawn in the C call), after it {after:,}; "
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
