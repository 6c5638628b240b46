"""The `ftc` command: list, run and report the paper's scenarios.

    ftc list
    ftc run <name-or-file> [--out DIR] [--compare KEY=on,off]... [--fault SPEC]... [--check]
    ftc report [--out DIR] [--only NAME]... [--check]

Progress goes to stderr (--quiet silences it).  Exit codes: 0 done; 1 --check and a claim
fails; 2 a bad scenario, fault spec or option (one line naming the file and the field).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .scenario import COMPARE_KEYS, ScenarioError

FAULT_HELP = ("inject a fault (repeatable): actuator:JOINT:KIND:t=T:mag=M[:key=value...] or "
              "sensor:JOINT:ENCODER:KIND:t=T:mag=M[...]; e.g. actuator:elbow:abrupt:t=8:mag=5, "
              "sensor:waist:primary:offset:t=5:mag=0.3")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ftc", description="The paper's fault-tolerant control scenarios, "
                                 "simulated through the generated C.")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="the built-in scenarios")
    run = sub.add_parser("run", help="run one scenario: metrics.json, traces.csv, plots (PNG + CSV)")
    run.add_argument("scenario", help="a built-in name (see `ftc list`) or a path to a TOML file")
    run.add_argument("--out", type=Path, help="output folder (default out/<name>)")
    run.add_argument("--compare", action="append", default=[], metavar="KEY=V1,V2",
                     help=f"replace the file's variants by these (repeatable: their product); KEY one of "
                          f"{', '.join(COMPARE_KEYS)}; ftc = adapt_f and sensor_ftc together")
    run.add_argument("--fault", action="append", default=[], metavar="SPEC", help=FAULT_HELP)
    rep = sub.add_parser("report", help="run every paper scenario: report.html, results.md, metrics.json")
    rep.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out)")
    rep.add_argument("--only", action="append", default=[], metavar="NAME", help="only these scenarios")
    rep.add_argument("--readme", type=Path, metavar="FILE",
                     help="also put results.md between FILE's results markers (the README)")
    for p in (run, rep):
        p.add_argument("--check", action="store_true",
                       help="exit 1 if a claim fails (other than a documented known issue)")
        p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return ap


def _progress(quiet: bool):
    return None if quiet else (lambda line: print(line, file=sys.stderr, flush=True))


def _list(args) -> int:
    from .scenario import builtin_names, load

    for name in builtin_names():
        sc = load(name)
        print(f"{name:8s} {sc.paper.get('figure', ''):8s} {sc.title}")
    return 0


def _print_claims(result: dict, only_failing: bool = False) -> bool:
    """Print the claims; False if one fails unexpectedly (known issues are not failures)."""
    from .report import fmt, status

    ok = True
    for c in result["claims"]:
        state = status(c)
        ok &= state != "FAILS"
        if only_failing and state in ("holds", "skipped"):
            continue
        print(f"  {state:11s} {c['text']}  [{fmt(c['metric'], c['value'], 'versus' in c)}]")
    return ok


def _run(args) -> int:
    from .report import write_run
    from .scenario import load

    sc = load(args.scenario, extra_faults=args.fault, compare=args.compare)
    out = args.out or Path("out") / sc.name
    result = write_run(sc, out, _progress(args.quiet))
    print(f"{sc.name}: {sc.title} -> {out}/metrics.json, traces.csv, "
          + ", ".join(result["plots"]))
    ok = _print_claims(result)
    return 1 if args.check and not ok else 0


def _report(args) -> int:
    from .report import splice_readme, summary_text, write_report

    results = write_report(args.out, args.only or None, _progress(args.quiet))
    if args.readme:
        splice_readme(args.readme, (args.out / "results.md").read_text())
    print(f"{args.out / 'report.html'}: {len(results)} scenarios, {summary_text(results)}; "
          f"results table in {args.out / 'results.md'}")
    ok = True
    for r in results:
        if any(c["passed"] is False for c in r["claims"]):
            print(f"{r['scenario']}:")
            ok &= _print_claims(r, only_failing=True)
    return 1 if args.check and not ok else 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"list": _list, "run": _run, "report": _report}[args.command](args)
    except ScenarioError as error:
        print(str(error).splitlines()[0], file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
