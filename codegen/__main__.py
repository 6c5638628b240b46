"""python -m codegen [robot.toml | ARM.urdf --tip LINK [--base LINK] [--name NAME] ...]
                    [--out DIR] [--force] [--check] [--quiet] [--urdf OUT.urdf]"""
from __future__ import annotations

import argparse
import filecmp
import sys
import tempfile
import time
from pathlib import Path

from ftc_input import MissingExtra, guarded, output_folder, require_extra

from .pipeline import REPO_DIR, generate
from .robot_description import RobotDescription, RobotFileError, load_robot

DEFAULT_ROBOTS = sorted((Path(__file__).parent / "robots").glob("*.toml"))
# In a checkout: its generated/ (what ftc_core ships); installed: ./generated
DEFAULT_OUT = REPO_DIR / "generated" if (REPO_DIR / "pyproject.toml").is_file() else Path("generated")
NEEDS = ("sympy", "casadi")



def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m codegen", description=
                                 "Derive robot dynamics in SymPy and write C into OUT/<robot>/.")
    ap.add_argument("robots", nargs="*", type=Path, default=DEFAULT_ROBOTS,
                    help="robot description files (default: codegen/robots/*.toml)")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT,
                    help=f"output root (default {DEFAULT_OUT})")
    ap.add_argument("--force", action="store_true", help="regenerate even when up to date")
    ap.add_argument("--check", action="store_true",
                    help="regenerate into a temporary folder and fail if OUT differs")
    ap.add_argument("--quiet", action="store_true", help="no per-stage progress on stderr")
    ap.add_argument("--tip", help="a URDF robot: the link the chain ends at")
    ap.add_argument("--base", help="a URDF robot: the link the chain starts at (default: the root)")
    ap.add_argument("--name", help="a URDF robot: its name (default: the URDF's, as a C identifier)")
    ap.add_argument("--urdf", type=Path, metavar="OUT", help="write the robot as URDF to OUT (no C)")
    args = ap.parse_args(argv)
    try:
        require_extra("python -m codegen", "codegen", NEEDS)
    except MissingExtra as missing:
        print(missing, file=sys.stderr)
        return 2
    progress = None if args.quiet else (lambda line: print(line, file=sys.stderr, flush=True))

    def body() -> int:
        robots = [_describe(path, args) for path in args.robots]
        _check_distinct_names(robots)
        if args.check:
            return _check(robots, args.out)
        if args.urdf:
            if len(robots) != 1:
                raise RobotFileError("--urdf", None, f"give exactly one robot, got {len(robots)}")
            from .urdf_export import to_urdf

            text = to_urdf(robots[0])
            try:
                args.urdf.write_text(text)
            except OSError as exc:
                raise RobotFileError(f"--urdf {args.urdf}", None,
                                     f"cannot write there: {exc.strerror or exc}") from None
            print(f"{args.urdf}: written")
            return 0
        output_folder(args.out, error=RobotFileError)
        for robot in robots:
            start = time.perf_counter()
            out_dir, done = generate(robot, args.out, force=args.force, progress=progress)
            what = "generated" if done else "up to date"
            print(f"{out_dir}: {what} ({time.perf_counter() - start:.2f} s)")
        return 0

    return guarded("python -m codegen", body, prefix="error: ", environment=(OSError,))


def _describe(path: Path, args) -> RobotDescription:
    """A robot file, TOML or (with --tip) URDF, loaded and validated."""
    if path.suffix.lower() == ".urdf":
        if not args.tip:
            raise RobotFileError(str(path), None, "--tip LINK is needed to pick the chain of a URDF")
        from .urdf_description import load_urdf

        return load_urdf(path, args.tip, args.base, args.name)
    for flag in ("tip", "base", "name"):
        if getattr(args, flag):
            raise RobotFileError(f"--{flag}", None, "applies to a .urdf file; a robot TOML names it in [robot]")
    return load_robot(path)


def _check_distinct_names(robots: list[RobotDescription]) -> None:
    """Two robots of one name would write the same OUT/<name>/, the second over the first."""
    first = {}
    for robot in robots:
        if robot.name in first:
            raise RobotFileError(robot.source, None, f"robot name {robot.name!r} is also {first[robot.name]}'s: "
                                 "both would write the same folder; give them different names")
        first[robot.name] = robot.source


def _check(robots: list[RobotDescription], out_root: Path) -> int:
    """The committed generated code must be what the generator writes now, byte for byte."""
    stale = []
    with tempfile.TemporaryDirectory() as tmp:
        for robot in robots:
            fresh_dir, _ = generate(robot, Path(tmp), force=True)
            committed = out_root / fresh_dir.name
            for path in sorted(fresh_dir.iterdir()):
                other = committed / path.name
                if not other.exists() or not filecmp.cmp(path, other, shallow=False):
                    stale.append(other)
            if committed.exists():
                stale += [p for p in committed.iterdir() if not (fresh_dir / p.name).exists()]
    for path in stale:
        print(f"stale: {path}", file=sys.stderr)
    if stale:
        print("generated code is not what codegen/ writes: run `make codegen` and commit",
              file=sys.stderr)
        return 1
    print("generated code is up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
