"""The `ftc` command: list, run and report the paper's scenarios.

    ftc list
    ftc run <name-or-file> [--out DIR] [--compare KEY=on,off]... [--fault SPEC]... [--replace-faults]
                           [--generated DIR]... [--check]
    ftc report [--out DIR] [--only NAME]... [--readme FILE] [--generated DIR]... [--check]
    ftc panel [--robot NAME] [--port P] [--host H] [--scenario NAME]
    ftc campaign SPEC.toml [--runs N] [--seed S] [--out DIR] [--scheduler ADDRESS] [--resume]

Progress goes to stderr (--quiet silences it; a diverged run is always reported).  Exit codes:
0 done; 1 --check and a claim fails or a run diverged; 2 a bad scenario, fault spec, option or
output folder (one line naming the file or option and the field); 3 an internal error (one
line; FTC_DEBUG=1 shows the traceback).  Nothing prints a traceback otherwise.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ftc_input import InputError, output_folder, require_extra

from .scenario import COMPARE_KEYS, kinds_help

FAULT_HELP = ("inject a fault (repeatable; the kinds and their fields are listed below): "
              "actuator:JOINT:KIND:t=T:mag=M[:key=value...] or sensor:JOINT:ENCODER:KIND:t=T[:key=value...]; "
              "e.g. actuator:elbow:abrupt:t=8:mag=5, sensor:waist:primary:offset:t=5:mag=0.3")


def _port(text: str) -> int:
    """A TCP port, 1 to 65535 (0, 'any free port', would not be the one printed)."""
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer from 1 to 65535, got {text!r}") from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"must be an integer from 1 to 65535, got {port}")
    return port


def _parser() -> argparse.ArgumentParser:
    from .version import describe

    epilog = kinds_help()
    ap = argparse.ArgumentParser(prog="ftc", description="The paper's fault-tolerant control scenarios, "
                                 "simulated through the generated C.", epilog=epilog,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--version", action="version", version=f"ftc {describe()}")
    sub = ap.add_subparsers(dest="command", required=True)
    lst = sub.add_parser("list", help="the built-in scenarios")
    run = sub.add_parser("run", help="run one scenario: metrics.json, traces.csv, plots (PNG + CSV)",
                         epilog=epilog, formatter_class=argparse.RawDescriptionHelpFormatter)
    run.add_argument("scenario", help="a built-in name (see `ftc list`) or a path to a TOML file")
    run.add_argument("--out", help="output folder (default out/<name>)")
    run.add_argument("--compare", action="append", default=[], metavar="KEY=V1,V2",
                     help=f"replace the file's variants by these (repeatable, one per KEY: their product); "
                          f"KEY one of {', '.join(COMPARE_KEYS)}; ftc = adapt_f and sensor_ftc together")
    run.add_argument("--fault", action="append", default=[], metavar="SPEC", help=FAULT_HELP)
    run.add_argument("--replace-faults", action="store_true",
                     help="run only the --fault faults: the file's own faults are dropped, and so are the "
                          "variants that name them by id")
    rep = sub.add_parser("report", help="run every paper scenario: report.html, results.md, metrics.json")
    rep.add_argument("--out", default="out", help="output folder (default out)")
    rep.add_argument("--only", action="append", default=[], metavar="NAME", help="only these scenarios")
    rep.add_argument("--readme", type=Path, metavar="FILE",
                     help="also put results.md between FILE's results markers (docs/results.md)")
    for p in (lst, run, rep):
        p.add_argument("--generated", action="append", default=[], metavar="DIR",
                       help="look for robot models in DIR first (repeatable; also $FTC_GENERATED)")
    pan = sub.add_parser("panel", help="the front panel: set up, run and compare in the browser")
    pan.add_argument("--robot", help="open on a blank set-up for this robot (default: scenario fig16)")
    pan.add_argument("--scenario", help="open on this shipped scenario")
    pan.add_argument("--port", type=_port, default=8050, help="port, 1 to 65535 (default 8050)")
    pan.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only)")
    from .campaign.cli import add_parser as add_campaign
    add_campaign(sub)
    for p in (run, rep):
        p.add_argument("--check", action="store_true",
                       help="exit 1 if a claim fails (other than a documented known issue) or a run diverges")
        p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return ap


def _progress(quiet: bool):
    return None if quiet else (lambda line: print(line, file=sys.stderr, flush=True))


def _list(args) -> int:
    from .scenario import builtin_names, load

    for name in builtin_names():
        sc = load(name, generated=args.generated)
        print(f"{name:8s} {sc.paper.get('figure', ''):8s} {sc.title}")
    return 0


def _print_claims(result: dict, only_failing: bool = False) -> bool:
    """Print the claims; False if one fails unexpectedly (known issues are not failures)."""
    from .report import claim_value, status

    ok = True
    for c in result["claims"]:
        state = status(c)
        ok &= state != "FAILS"
        if only_failing and state in ("holds", "skipped"):
            continue
        print(f"  {state:11s} {c['text']}  [{claim_value(c)}]")
    return ok


def _diverged(result: dict) -> bool:
    """Report every diverged variant on stderr; True if there was one."""
    bad = [(label, v["divergence"]) for label, v in result["variants"].items() if v.get("diverged")]
    for label, d in bad:
        print(f"{result['scenario']}: variant '{label}' DIVERGED at t = {d['time']:g} s ({d['joint']}: "
              f"{d['reason']}); its metrics are not computed", file=sys.stderr)
    return bool(bad)


def _run(args) -> int:
    from .report import write_run
    from .scenario import load

    sc = load(args.scenario, extra_faults=args.fault, compare=args.compare, replace_faults=args.replace_faults,
              generated=args.generated)
    out = output_folder(str(Path("out") / sc.name) if args.out is None else args.out)
    result = write_run(sc, out, _progress(args.quiet))
    print(f"{sc.name}: {sc.title} -> {out}/metrics.json, traces.csv, "
          + ", ".join(result["plots"]))
    ok = _print_claims(result)
    ok &= not _diverged(result)
    return 1 if args.check and not ok else 0


def _report(args) -> int:
    from .report import check_readme, splice_readme, summary_text, write_report

    for name in args.only:
        if not name.strip():
            raise InputError("--only", None, f"must name a scenario (see `ftc list`), got {name!r}")
    if args.readme:
        check_readme(args.readme)
    out = output_folder(args.out)
    results = write_report(out, args.only or None, _progress(args.quiet), generated=args.generated)
    if args.readme:
        splice_readme(args.readme, (out / "results.md").read_text())
    print(f"{out / 'report.html'}: {len(results)} scenarios, {summary_text(results)}; "
          f"results table in {out / 'results.md'}")
    ok = True
    for r in results:
        ok &= not _diverged(r)
        if any(c["passed"] is False for c in r["claims"]):
            print(f"{r['scenario']}:")
            ok &= _print_claims(r, only_failing=True)
    return 1 if args.check and not ok else 0


def _panel(args) -> int:
    require_extra("ftc panel", "panel", ("dash",))
    from .panel.app import serve
    from .panel.runner import SetupError

    try:
        serve(args.robot, args.host, args.port, args.scenario)
    except SetupError as error:
        print(str(error), file=sys.stderr)
        return 2
    return 0


def _campaign(args) -> int:
    from .campaign.cli import main as campaign_main

    return campaign_main(args)


def main(argv=None) -> int:
    from ftc_input import guarded

    from .build import BuildError
    from .locate import check_roots

    args = _parser().parse_args(argv)
    commands = {"list": _list, "run": _run, "report": _report, "panel": _panel, "campaign": _campaign}

    def body() -> int:
        check_roots(getattr(args, "generated", ()))     # --generated and $FTC_GENERATED: real folders
        return commands[args.command](args)

    # environment: no compiler, no generated model, an output that cannot be written
    return guarded("ftc", body, environment=(BuildError, FileNotFoundError, OSError))


if __name__ == "__main__":
    raise SystemExit(main())
