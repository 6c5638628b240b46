"""Measure how much the README's results table moves: over noise seeds, and with glibc's
FMA/AVX2 code paths off (other last bits from libm, as on another machine).

    python tools/results_spread.py [--offsets 0,1,2,3,4] [--out tests/results_spread.json]

Every built-in scenario runs with its file's seed plus each offset in this process, and once
more (offset 0) in a child process started with GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA.  Each
numeric cell of the results table (ftc_core.report.result_rows, printed with 6 digits here) is
compared with its value in the default run (offset 0, this process).  Per column, the largest
relative deviation is written to OUT with the tolerance tests/test_cli.py allows: twice the
largest deviation seen, so that a machine as far from this one as the sources measured here
still passes, and a change of the design (a moved result) does not.  `make spread` runs this.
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


def deviations(base: list[list[str]], other: list[list[str]]) -> dict[str, float]:
    """Largest relative deviation per column, other vs base (rows must match one to one)."""
    if [r[:4] for r in base] != [r[:4] for r in other] or [r[8] for r in base] != [r[8] for r in other]:
        raise SystemExit("the rows or the claims differ between runs: a result is not stable")
    worst = dict.fromkeys(COLUMNS.values(), 0.0)
    for a, b in zip(base, other):
        for k, (xs, ys) in {k: (cells(a)[k], cells(b)[k]) for k in COLUMNS}.items():
            if len(xs) != len(ys):
                raise SystemExit(f"cell {a[:4]} column {COLUMNS[k]}: {a[k]!r} against {b[k]!r}")
            for x, y in zip(xs, ys):
                scale = max(abs(x), abs(y))
                if scale:
                    worst[COLUMNS[k]] = max(worst[COLUMNS[k]], abs(x - y) / scale)
    return worst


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
    worst = {c: max(s[c] for s in sources.values()) for c in COLUMNS.values()}
    out = {"doc": "Largest relative deviation of each results-table column from the default run "
                  "(file seeds, this machine's libm paths), per source; tolerance = 2 x the worst. "
                  "Written by `make spread` (tools/results_spread.py).",
           "sources": sources, "worst": worst, "tolerance": {c: round(2 * w, 3) for c, w in worst.items()}}
    args.out.write_text(json.dumps(out, indent=2) + "\n")
    for source, dev in sources.items():
        print(f"{source:32s} " + "  ".join(f"{c}: {100 * v:.1f} %" for c, v in dev.items()))
    print(f"tolerance written to {args.out}: " + ", ".join(f"{c} {100 * v:.0f} %" for c, v in out["tolerance"].items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
