"""Measure how much the results table (docs/results.md) moves: over noise seeds, and with glibc's
FMA/AVX2 code paths off (other last bits from libm, as on another machine).

    python tools/results_spread.py [--offsets 0,1,2,3,4] [--out tests/results_spread.json]

Every built-in scenario runs with its file's seed plus each offset in this process, and once
more (offset 0) in a child process started with GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA.  Each
numeric cell of the results table (ftc_core.report.result_rows, printed with 6 digits here) is
compared with its value in the default run (offset 0, this process).  Per cell, the largest
relative deviation over the sources is written to OUT with the tolerance tests/test_cli.py
allows for it: twice the largest deviation seen, at least MIN_TOLERANCE, so that a machine as far
from this one as the sources measured here still passes, while a moved result (a change of the
design) does not.  Per column, the worst deviation of each source is printed and written too.
`make spread` runs this.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e-?\d+)?")
COLUMNS = {4: "rms_error_after [mrad]", 5: "recovery [ms]", 6: "isolation [ms]", 7: "peak torque [N m]"}
HWCAPS_OFF = "glibc.cpu.hwcaps=-AVX2,-FMA"
MIN_TOLERANCE = 0.02      # relative: what a cell that never moved here may still move elsewhere




def table(offset: int) -> list[list[str]]:
    from ftc_core import metrics, report, scenario

    results = []
    for name in scenario.builtin_names():
        sc = scenario.load(name)
        sc = dataclasses.replace(sc, sensing=dict(sc.sensing, seed=sc.sensing["seed"] + offset))
        results.append(metrics.compute(sc, scenario.run(sc)))
    return report.result_rows(results, digits=6)


def cells(row: list[str]) -> dict[int, list[float]]:
    return {k: [float(x) for x in NUMBER.findall(row[k])] for k in COLUMNS}


def deviations(base: list[list[str]], other: list[list[str]]) -> dict[str, dict[str, float]]:
    """Per cell ("row key :: column"), the largest relative deviation of other from base (the
    rows and claims must match one to one)."""
    if [r[:4] for r in base] != [r[:4] for r in other] or [r[8] for r in base] != [r[8] for r in other]:
        raise SystemExit("the rows or the claims differ between runs: a result is not stable")
    from ftc_core.report import row_keys

    out = {}
    for key, a, b in zip(row_keys(base), base, other):
        for k, column in COLUMNS.items():
            xs, ys = cells(a)[k], cells(b)[k]
            if len(xs) != len(ys):
                raise SystemExit(f"{key}, {column}: {a[k]!r} against {b[k]!r}")
            worst = 0.0
            for x, y in zip(xs, ys):
                scale = max(abs(x), abs(y))
                worst = max(worst, abs(x - y) / scale if scale else 0.0)
            out[f"{key} :: {column}"] = worst
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--offsets", default="0,1,2,3,4")
    ap.add_argument("--out", type=Path, default=Path("tests/results_spread.json"))
    ap.add_argument("--rows-only", action="store_true", help="print this process's offset-0 rows as JSON")
    args = ap.parse_args(argv)
    if args.rows_only:
        print(json.dumps(table(0)))
        return 0
    offsets = [int(x) for x in args.offsets.split(",")]
    base = table(0)
    sources = {f"seed +{k}": deviations(base, table(k)) for k in offsets if k}
    child = subprocess.run([sys.executable, __file__, "--rows-only"], capture_output=True, text=True,
                           env=dict(os.environ, GLIBC_TUNABLES=HWCAPS_OFF), check=True)
    sources[HWCAPS_OFF] = deviations(base, json.loads(child.stdout))
    per_cell = {cell: max(dev[cell] for dev in sources.values()) for cell in next(iter(sources.values()))}
    by_column = {name: {c: max(v for cell, v in dev.items() if cell.endswith(c)) for c in COLUMNS.values()}
                 for name, dev in sources.items()}
    out = {"doc": "Relative deviation of each results-table cell from the default run (file seeds, "
                  "this machine's libm code paths) over noise seeds +1..+4 and glibc's FMA/AVX2 paths "
                  "off; tolerance = max(2 x the largest deviation, MIN_TOLERANCE). Written by "
                  "`make spread` (tools/results_spread.py).",
           "min_tolerance": MIN_TOLERANCE,
           "worst_by_source_and_column": by_column,
           "tolerance": {cell: round(max(2 * v, MIN_TOLERANCE), 3) for cell, v in per_cell.items()}}
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    for source, dev in by_column.items():
        print(f"{source:32s} " + "  ".join(f"{c}: {100 * v:.1f} %" for c, v in dev.items()))
    tol = sorted(out["tolerance"].values())
    print(f"per-cell tolerances written to {args.out}: median {100 * tol[len(tol) // 2]:.0f} %, "
          f"largest {100 * tol[-1]:.0f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
