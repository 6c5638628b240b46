"""`make demo`: run every paper scenario and write the report, i.e. `ftc report --out out`.

Writes out/report.html (self-contained), out/results.md, out/metrics.json and, per
scenario, out/<name>/ with metrics.json and the plots (PNG, each with its CSV).
"""
from __future__ import annotations

import sys

from .cli import main as ftc


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else list(argv)
    return ftc(["report", *(args or ["--out", "out"])])


if __name__ == "__main__":
    raise SystemExit(main())
