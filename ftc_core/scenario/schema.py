"""A scenario file's top level: robot, run size, controller, sensing, references, focus.

`load` checks the whole file (through ftc_input.Table) before anything is simulated; the
faults, variants and claims it names are read by .faults and .variants.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from ftc_input import REQUIRED, InputError, Table, read_toml

from .. import locate
from ..design import ENCODER_COUNTS_PER_DEGREE, ENCODER_NOISE
from ..robot import ManifestError, read_manifest
from ..trajectory import Hold, Sinusoid, SmoothMove, Waypoints

LOOPS = ("tick", "controller")
FLAGS = ("adapt_f", "adapt_rho", "friction_comp", "sensor_ftc", "paper_ftc")
TOP_KEYS = ("title", "robot", "duration", "dt", "friction", "loop", "focus", "controller", "sensing",
            "reference", "faults", "variants", "claims", "paper")
CONTROLLER_KEYS = ("bandwidth", "threshold", "adapt_f", "adapt_rho", "gamma_rho", "friction_comp",
                   "sensor_ftc", "paper_ftc")
PAPER_THRESHOLD = 0.22   # rad: the paper's residual threshold, with its super-twisting observers
SENSING_KEYS = ("counts_per_degree", "noise_std", "velocity_noise_std", "seed")
PAPER_KEYS = ("figure", "shows", "differences")
REFERENCE_TYPES = {              # type -> (class, its fields; optional ones default to 0)
    "hold": (Hold, ("value",)),
    "move": (SmoothMove, ("start", "target", "t0", "duration")),
    "sinusoid": (Sinusoid, ("offset", "amplitude", "frequency", "phase", "ramp")),
    "waypoints": (Waypoints, ("times", "positions")),
}
OPTIONAL_REFERENCE = ("phase", "ramp")

# Run size.  Every variant keeps its traces until the plots are drawn: measured, 2.1 kB per tick
# and variant for the 5-joint arm (peak RSS of `ftc run`, one variant, 20 s and 80 s at 1 kHz:
# 212 and 339 MB).  MAX_TICKS keeps a variant at about 0.2 GB, a six-variant figure near 1.5 GB.
MAX_TICKS = 100_000
DT_RANGE = (1e-5, 0.1)           # s: a 100 kHz to 10 Hz servo loop
# Sensing within what an encoder can be: 0 (ideal) or 0.1 to 1e6 counts per degree (a 26-bit
# absolute encoder has 1.9e5), noise at most 0.1 rad (6 degrees) and 10 rad/s.
COUNTS_RANGE = (0.1, 1e6)
NOISE_MAX = 0.1
VELOCITY_NOISE_MAX = 10.0
SEED_MAX = 2**63 - 1     # TOML's largest integer (the generated PRNG takes 64 bits)


class ScenarioError(InputError):
    """A scenario that cannot run; str() is one line naming the file, the table and the field."""


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    title: str
    robot: str           # as the file names it
    model: str           # its generated folder
    joints: tuple[str, ...]
    tau_max: np.ndarray
    duration: float
    dt: float
    references: tuple
    focus: tuple[int, ...]
    bandwidth: np.ndarray
    threshold: np.ndarray | None   # None: derived from the encoders
    gamma_rho: float
    sensing: dict        # q_quantum, noise_std, velocity_noise_std, seed
    faults: tuple        # every Fault of the file and the command line
    variants: tuple
    claims: tuple        # dicts, see metrics.evaluate_claims
    paper: dict = field(default_factory=dict)
    modified: bool = False   # --fault or --compare: the file's claims are not checked

    @property
    def first_fault_time(self) -> float:
        """The scenario's earliest fault: splits 'before' and 'after' for fault-free variants."""
        return min((f.model.t0 for f in self.faults), default=math.inf)


def builtin_names() -> list[str]:
    return sorted(p.stem for p in locate.scenario_dir().glob("*.toml"))


def resolve(name_or_path) -> Path:
    """A built-in scenario's name (fig10) or a path to a TOML file."""
    text = str(name_or_path)
    path = Path(text)
    if not text:
        raise ScenarioError("", None, "no scenario given (a built-in name, see `ftc list`, or a path to a .toml file)")
    if path.suffix == ".toml" or path.exists():
        if path.is_dir():
            raise ScenarioError(text, None, "is a directory, not a scenario file")
        if not path.is_file():
            raise ScenarioError(text, None, "no such scenario file")
        return path
    builtin = locate.scenario_dir() / f"{text}.toml"
    if not builtin.is_file():
        raise ScenarioError("", None, f"unknown scenario {text!r} (built-in: "
                                      f"{', '.join(builtin_names()) or 'none found'}; or a path to a .toml file)")
    return builtin


def display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def read(path: Path) -> Table:
    """The file's top-level table."""
    where = display(path)
    data, _ = read_toml(path, where, ScenarioError)
    return Table(data, where, TOP_KEYS, ScenarioError)


def run_size(top: Table) -> tuple[float, float]:
    """(duration, dt), the run at most MAX_TICKS ticks."""
    duration = top.number("duration", above=0)
    dt = top.number("dt", 1e-3, above=0)
    if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
        top.fail("dt", f"the servo period must be in [{DT_RANGE[0]:g}, {DT_RANGE[1]:g}] s, got {dt:g}")
    if dt > duration:
        top.fail("dt", f"the servo period {dt:g} s is longer than the run ({duration:g} s)")
    if duration / dt > MAX_TICKS:
        top.fail("duration", f"{duration:g} s at dt = {dt:g} s is {duration / dt:.3g} ticks; at most "
                             f"{MAX_TICKS} per run (memory: see docs/scenarios.md, Limits)")
    return duration, dt


def robot(top: Table, path: Path, generated: Sequence[Path]) -> tuple[str, str, dict]:
    """(its name in the file, its generated folder, its manifest); a path is relative to the
    scenario file."""
    name = top.text("robot")
    folder = locate.find_model(name, generated, relative_to=path.parent)
    if folder is None:
        known = locate.known_models(generated)
        top.fail("robot", f"unknown robot {name!r} (robots: {', '.join(known) or 'none found'}; "
                          "or a generated folder, --generated DIR, $FTC_GENERATED)")
    try:
        return name, str(folder), read_manifest(folder)
    except ManifestError as exc:
        top.fail("robot", str(exc))
    except (OSError, ValueError) as exc:
        top.fail("robot", f"{folder}/manifest.json is unreadable: {exc}")


def controller(top: Table, n: int) -> tuple[Table, np.ndarray, np.ndarray, float]:
    ctl = top.table("controller", CONTROLLER_KEYS, {})
    bandwidth = np.array(ctl.numbers("bandwidth", (60.0,) * n, size=n, scalar_ok=True, above=0, high=1e4))
    # absent: derived from the encoders (design.tick_params); paper_ftc uses PAPER_THRESHOLD
    threshold = (np.array(ctl.numbers("threshold", None, size=n, scalar_ok=True, above=0, high=math.pi))
                 if ctl.has("threshold") else None)
    return ctl, bandwidth, threshold, ctl.number("gamma_rho", 10.0, low=0, high=1e6)


def sensing(top: Table) -> dict:
    sens = top.table("sensing", SENSING_KEYS, {})
    counts = sens.number("counts_per_degree", ENCODER_COUNTS_PER_DEGREE, low=0, high=COUNTS_RANGE[1])
    if 0 < counts < COUNTS_RANGE[0]:
        sens.fail("counts_per_degree", f"must be 0 (no quantisation) or >= {COUNTS_RANGE[0]:g}, got {counts:g}")
    return {"q_quantum": float(np.radians(1.0 / counts)) if counts > 0 else 0.0,
            "noise_std": sens.number("noise_std", ENCODER_NOISE, low=0, high=NOISE_MAX),
            "velocity_noise_std": sens.number("velocity_noise_std", 2e-3, low=0, high=VELOCITY_NOISE_MAX),
            "seed": sens.integer("seed", 1, low=0, high=SEED_MAX)}


def references(top: Table, joints, limits, duration, dt) -> tuple:
    """One trajectory per joint (unlisted joints hold 0), inside the joint's range and speed."""
    raw = top.raw("reference", {})
    for key in raw if isinstance(raw, dict) else ():
        if key not in joints:
            raise top.error(f"{top.where}: reference", key, f"unknown joint {key!r} (joints: {', '.join(joints)})")
    section = top.table("reference", joints, {})
    t = np.arange(0.0, duration + dt / 2, dt)
    out = []
    all_fields = ("type",) + tuple(k for _, keys in REFERENCE_TYPES.values() for k in keys)
    for i, joint in enumerate(joints):
        if joint not in section.data:
            out.append(Hold(0.0))
            continue
        where = f"{top.where}: reference.{joint}"
        kind = section.table(joint, all_fields, where=where).text("type", choices=tuple(REFERENCE_TYPES))
        cls, keys = REFERENCE_TYPES[kind]
        table = section.table(joint, ("type",) + keys, where=where)
        args = {k: table.numbers(k) if k in ("times", "positions")
                else table.number(k, 0.0 if k in OPTIONAL_REFERENCE else REQUIRED) for k in keys}
        ref = table.build(cls, **args)
        at = np.union1d(t, [p for p in ref.speed_peaks() if 0.0 <= p <= t[-1]])   # a one-tick move's peak too
        q, qd, _ = ref.evaluate(at)
        lo, hi, vmax = limits["q_min"][i], limits["q_max"][i], limits["qd_max"][i]
        if q.min() < lo or q.max() > hi:
            k = int(np.argmax((q < lo) | (q > hi)))
            table.fail(None, f"leaves the joint range [{lo:g}, {hi:g}] rad (q_d = {q[k]:.4g} rad at "
                             f"t = {at[k]:g} s)")
        if np.abs(qd).max() > vmax:
            k = int(np.argmax(np.abs(qd)))
            table.fail(None, f"exceeds the joint's speed limit qd_max = {vmax:g} rad/s "
                             f"(qd_d = {qd[k]:.4g} rad/s at t = {at[k]:g} s)")
        out.append(ref)
    return tuple(out)


def focus(top: Table, joints, refs, faults) -> tuple[int, ...]:
    """The joints the plots and tables show: `focus`, else the faulted and moving joints."""
    if top.has("focus"):
        names = top.raw("focus")
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            top.fail("focus", "must be a non-empty list of joint names")
        for k, name in enumerate(names):
            if name not in joints:
                top.fail("focus", f"unknown joint {name!r} (joints: {', '.join(joints)})")
            if name in names[:k]:
                top.fail("focus", f"lists a joint twice ({name!r})")
        return tuple(joints.index(n) for n in names)
    picked = {joints.index(f.joint) for f in faults} | {i for i, r in enumerate(refs) if not isinstance(r, Hold)}
    return tuple(sorted(picked)) or (0,)


def paper(top: Table) -> dict:
    table = top.table("paper", PAPER_KEYS, {})
    return {k: table.text(k) for k in PAPER_KEYS if table.has(k)}
