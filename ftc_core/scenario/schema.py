"""Scenarios: one TOML file per result of the paper -> a validated Scenario -> simulated runs.

`load(name_or_path)` checks the whole file before anything is simulated and raises
ScenarioError with one line naming the file and the field, e.g.
    scenarios/bad.toml: faults[0]: field 'joint': unknown joint 'elbw' (joints: waist, ...)
`run(scenario)` simulates every variant.  loop = "tick" (the default) runs the firmware tick
<robot>_ftc_tick through simulate_ftc: two encoders per joint, observer velocity, isolation
and switching, adaptive backstepping -- the C the firmware runs.  loop = "controller" runs
simulate (<robot>_closed_loop: the control law fed the measured position and velocity, no
observer, as in the paper's actuator FTC, its Fig 7); actuator faults only.

File layout (scenarios/fig10.toml is a commented example):
    title, robot, duration, dt (servo period), friction, loop, focus
    [controller]  bandwidth, threshold, adapt_f, adapt_rho, gamma_rho, friction_comp, sensor_ftc
    [sensing]     counts_per_degree, noise_std, velocity_noise_std, seed
    [reference]   <joint> = {type = "hold" | "move" | "sinusoid" | "waypoints", ...}; others hold 0
    [[faults]]    type = "actuator" | "sensor", joint, kind, t0, magnitude, ... (optional id)
    [[variants]]  label, faults (true | false | [ids]), loop, friction, adapt_f, adapt_rho,
                  friction_comp, sensor_ftc -- each overrides the base configuration
    [[claims]]    text, variant, joint, metric, versus, min | max | equals | never, baseline,
                  checks (the paper's statement it tests), known_issue
    [paper]       figure, shows, differences
"""
from __future__ import annotations

import itertools
import json
import math
import re
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from . import faults as actuator_faults
from . import sensor_faults
from .faults import ActuatorFault
from .robot import REPO_GENERATED
from .sensor_faults import SensorFault
from .trajectory import Hold, Sinusoid, SmoothMove, Waypoints

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"
LOOPS = ("tick", "controller")
FLAGS = ("adapt_f", "adapt_rho", "friction_comp", "sensor_ftc")
LABEL = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _=+.()-]*$")
_REQUIRED = object()

TOP_KEYS = ("title", "robot", "duration", "dt", "friction", "loop", "focus", "controller", "sensing",
            "reference", "faults", "variants", "claims", "paper")
CONTROLLER_KEYS = ("bandwidth", "threshold", "adapt_f", "adapt_rho", "gamma_rho", "friction_comp",
                   "sensor_ftc")
SENSING_KEYS = ("counts_per_degree", "noise_std", "velocity_noise_std", "seed")
ACTUATOR_KEYS = ("type", "id", "joint", "kind", "t0", "magnitude", "growth", "time_constant", "period",
                 "duty", "intervals", "t_end")
SENSOR_KEYS = ("type", "id", "joint", "encoder", "kind", "t0", "magnitude", "period", "duty", "t_end")
VARIANT_KEYS = ("label", "faults", "loop", "friction") + FLAGS
CLAIM_KEYS = ("text", "variant", "joint", "metric", "versus", "min", "max", "equals", "never",
              "baseline", "checks", "known_issue")
PAPER_KEYS = ("figure", "shows", "differences")
REFERENCE_TYPES = {              # type -> (class, its fields; optional ones default to 0)
    "hold": (Hold, ("value",)),
    "move": (SmoothMove, ("start", "target", "t0", "duration")),
    "sinusoid": (Sinusoid, ("offset", "amplitude", "frequency", "phase", "ramp")),
    "waypoints": (Waypoints, ("times", "positions")),
}
OPTIONAL_REFERENCE = ("phase", "ramp")


class ScenarioError(ValueError):
    """A scenario that cannot run; the message is one line naming the file and the field."""


# --- reading TOML tables with errors that name the file and the field ---------------------

def _show(value) -> str:
    kind = {bool: "boolean", int: "integer", float: "number", str: "string", list: "array",
            dict: "table"}.get(type(value), type(value).__name__)
    return kind if isinstance(value, (dict, list)) else f"{kind} {value!r}"


class _Table:
    """One TOML table; every error names `where` (file and path) and the field."""

    def __init__(self, data, where: str, allowed: Sequence[str]):
        self.where = where
        if not isinstance(data, dict):
            raise ScenarioError(f"{where}: must be a table, got {_show(data)}")
        unknown = sorted(set(data) - set(allowed))
        if unknown:
            raise ScenarioError(f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(allowed)})")
        self.data = data

    def fail(self, key: str, message: str):
        raise ScenarioError(f"{self.where}: field {key!r}: {message}")

    def has(self, key: str) -> bool:
        return key in self.data

    def _get(self, key, default):
        if key in self.data:
            return self.data[key], True
        if default is _REQUIRED:
            self.fail(key, "missing")
        return default, False

    def number(self, key, default=_REQUIRED, *, low=None, above=None) -> float:
        """A finite number; low: >= low, above: > above."""
        value, given = self._get(key, default)
        if not given:
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"must be a number, got {_show(value)}")
        value = float(value)
        if not math.isfinite(value):
            self.fail(key, f"must be finite, got {value}")
        if low is not None and value < low:
            self.fail(key, f"must be >= {low:g}, got {value:g}")
        if above is not None and value <= above:
            self.fail(key, f"must be > {above:g}, got {value:g}")
        return value

    def numbers(self, key, default=_REQUIRED, *, size=None, scalar_ok=False, above=None) -> np.ndarray:
        """A list of finite numbers (of `size`); with scalar_ok a single number for every entry."""
        value, given = self._get(key, default)
        if not given:
            return value
        if scalar_ok and not isinstance(value, list):
            return np.full(size, _Table({key: value}, self.where, [key]).number(key, above=above))
        if not isinstance(value, list) or any(isinstance(v, bool) or not isinstance(v, (int, float))
                                              for v in value):
            self.fail(key, f"must be a list of numbers, got {_show(value)}")
        if size is not None and len(value) != size:
            self.fail(key, f"must have {size} entries, got {len(value)}")
        out = np.array(value, dtype=float)
        if not np.all(np.isfinite(out)):
            self.fail(key, f"must be finite, got {value}")
        if above is not None and np.any(out <= above):
            self.fail(key, f"must be > {above:g}, got {value}")
        return out

    def boolean(self, key, default=_REQUIRED) -> bool:
        value, given = self._get(key, default)
        if given and not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {_show(value)}")
        return value

    def text(self, key, default=_REQUIRED, choices=None) -> str:
        value, given = self._get(key, default)
        if not given:
            return value
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {_show(value)}")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value

    def table(self, key, allowed) -> "_Table":
        return _Table(self._get(key, {})[0], f"{self.where}: {key}", allowed)

    def joint(self, key, joints: Sequence[str]) -> int:
        name = self.text(key)
        if name not in joints:
            self.fail(key, f"unknown joint {name!r} (joints: {', '.join(joints)})")
        return list(joints).index(name)


def _wrap(table: _Table, error: ValueError):
    """Re-raise a model class's ValueError ("fault 'duty': ..." / "SmoothMove 'duration': ...")
    as a scenario error on that field."""
    match = re.match(r"^[\w ]*?'(\w+)': (.*)$", str(error))
    if match:
        table.fail(match.group(1), match.group(2))
    raise ScenarioError(f"{table.where}: {error}") from None


# --- the scenario --------------------------------------------------------------------------

@dataclass(frozen=True)
class Fault:
    """One fault of the scenario: its id, its joint's name, the model object."""

    id: str
    joint: str
    model: ActuatorFault | SensorFault
    cli: bool = False    # from --fault: added to every variant that injects faults (sensor
                         # faults: every such variant with encoders, loop "tick")

    @property
    def is_sensor(self) -> bool:
        return isinstance(self.model, SensorFault)

    def describe(self) -> str:
        m = self.model
        if self.is_sensor:
            unit = {"drift": " rad/s", "gain": " (relative)"}.get(m.kind, " rad")
            size = "" if m.kind in ("stuck", "nan", "dropouts") else f" {m.magnitude:g}{unit}"
            return f"sensor {self.joint} {m.encoder} {m.kind}{size} at {m.t0:g} s"
        unit = "" if m.kind == "loe" else " N m"
        return f"actuator {self.joint} {m.kind} {m.magnitude:g}{unit} at {m.t0:g} s"


@dataclass(frozen=True)
class Variant:
    label: str
    loop: str            # "tick" | "controller"
    friction: bool       # LuGre friction in the plant
    flags: dict          # adapt_f, adapt_rho, friction_comp, sensor_ftc
    faults: tuple        # the Faults this variant injects

    @property
    def first_fault_time(self) -> float:
        return min((f.model.t0 for f in self.faults), default=math.inf)


@dataclass(frozen=True)
class Scenario:
    name: str
    path: Path
    title: str
    robot: str           # a robot name under generated/, or a generated folder
    joints: tuple[str, ...]
    tau_max: np.ndarray
    duration: float
    dt: float
    references: tuple
    focus: tuple[int, ...]
    bandwidth: np.ndarray
    threshold: np.ndarray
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
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def resolve(name_or_path) -> Path:
    """A built-in scenario's name (fig10) or a path to a TOML file."""
    text = str(name_or_path)
    path = Path(text)
    if path.suffix == ".toml" or path.exists():
        if not path.is_file():
            raise ScenarioError(f"{text}: no such scenario file")
        return path
    builtin = SCENARIO_DIR / f"{text}.toml"
    if not builtin.is_file():
        raise ScenarioError(f"unknown scenario {text!r} (built-in: {', '.join(builtin_names())})")
    return builtin


def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def load(name_or_path, *, extra_faults: Sequence[str] = (), compare: Sequence[str] = ()) -> Scenario:
    """Load and validate a scenario.  extra_faults: --fault specs (parse_fault_spec), added to
    every variant that injects faults; compare: --compare specs, whose product replaces the
    file's variants (compare_variants).  Either way the file's claims are then not checked."""
    path = resolve(name_or_path)
    where = _display(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{where}: invalid TOML: {error}") from None
    top = _Table(data, where, TOP_KEYS)
    title = top.text("title")
    robot, manifest = _robot(top, path)
    joints = tuple(j["name"] for j in manifest["joints"])
    limits = {k: np.array([j[k] for j in manifest["joints"]])
              for k in ("q_min", "q_max", "qd_max", "tau_max")}
    duration = top.number("duration", above=0)
    dt = top.number("dt", 1e-3, above=0)
    if dt > duration:
        top.fail("dt", f"the servo period {dt:g} s is longer than the run ({duration:g} s)")

    ctl = top.table("controller", CONTROLLER_KEYS)
    n = len(joints)
    bandwidth = ctl.numbers("bandwidth", np.full(n, 60.0), size=n, scalar_ok=True, above=0)
    threshold = ctl.numbers("threshold", np.full(n, 0.22), size=n, scalar_ok=True, above=0)
    base = {"loop": top.text("loop", "tick", LOOPS), "friction": top.boolean("friction", True),
            "adapt_f": ctl.boolean("adapt_f", True), "adapt_rho": ctl.boolean("adapt_rho", False),
            "friction_comp": ctl.boolean("friction_comp", True),
            "sensor_ftc": ctl.boolean("sensor_ftc", True)}

    references = _references(top, joints, limits, duration, dt)
    raw_faults = data.get("faults", [])
    if not isinstance(raw_faults, list):
        top.fail("faults", "must be an array of tables ([[faults]])")
    faults = [_fault(t, f"{where}: faults[{k}]", joints, duration, f"fault{k}")
              for k, t in enumerate(raw_faults)]
    faults += [_fault(parse_fault_spec(spec), f"--fault {spec!r}", joints, duration, f"cli{k}", cli=True)
               for k, spec in enumerate(extra_faults)]
    ids = [f.id for f in faults]
    if len(set(ids)) != len(ids):
        top.fail("faults", f"duplicate id {next(i for i in ids if ids.count(i) > 1)!r}")

    if compare:
        variants = tuple(_variant(t, f"--compare {' '.join(compare)}", base, faults)
                         for t in compare_variants(compare))
    else:
        raw = data.get("variants", [{"label": "base"}])
        if not isinstance(raw, list) or not raw:
            top.fail("variants", "must be a non-empty array of tables ([[variants]])")
        variants = tuple(_variant(t, f"{where}: variants[{k}]", base, faults) for k, t in enumerate(raw))
    labels = [v.label for v in variants]
    if len(set(labels)) != len(labels):
        top.fail("variants", f"duplicate label {next(l for l in labels if labels.count(l) > 1)!r}")

    paper = top.table("paper", PAPER_KEYS)
    return Scenario(
        name=path.stem, path=path, title=title, robot=robot, joints=joints, tau_max=limits["tau_max"],
        duration=duration, dt=dt, references=references, focus=_focus(top, joints, references, faults),
        bandwidth=bandwidth, threshold=threshold, gamma_rho=ctl.number("gamma_rho", 10.0, low=0),
        sensing=_sensing(top), faults=tuple(faults), variants=variants,
        claims=_claims(top, data, joints, None if compare else labels),
        paper={k: paper.text(k) for k in PAPER_KEYS if paper.has(k)},
        modified=bool(extra_faults or compare))


def _robot(top: _Table, path: Path) -> tuple[str, dict]:
    """(name or generated folder, its manifest); a folder is relative to the scenario file."""
    name = top.text("robot")
    folder = REPO_GENERATED / name if "/" not in name else (path.parent / name).resolve()
    if not (folder / "manifest.json").is_file():
        known = sorted(p.parent.name for p in REPO_GENERATED.glob("*/manifest.json"))
        top.fail("robot", f"unknown robot {name!r} (robots: {', '.join(known)})")
    return (name if "/" not in name else str(folder)), json.loads((folder / "manifest.json").read_text())


def _sensing(top: _Table) -> dict:
    sens = top.table("sensing", SENSING_KEYS)
    counts = sens.number("counts_per_degree", 48.0, low=0)
    seed = sens.data.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        sens.fail("seed", f"must be a non-negative integer, got {_show(seed)}")
    return {"q_quantum": float(np.radians(1.0 / counts)) if counts > 0 else 0.0,
            "noise_std": sens.number("noise_std", 1e-4, low=0),
            "velocity_noise_std": sens.number("velocity_noise_std", 2e-3, low=0), "seed": seed}


def _references(top: _Table, joints, limits, duration, dt) -> tuple:
    """One trajectory per joint (unlisted joints hold 0), inside the joint's range and speed."""
    raw = top.data.get("reference", {})
    for key in raw if isinstance(raw, dict) else ():
        if key not in joints:
            raise ScenarioError(f"{top.where}: reference: field {key!r}: unknown joint {key!r} "
                                f"(joints: {', '.join(joints)})")
    section = top.table("reference", joints)
    t = np.arange(0.0, duration + dt / 2, dt)
    out = []
    all_fields = ("type",) + tuple(k for _, keys in REFERENCE_TYPES.values() for k in keys)
    for i, joint in enumerate(joints):
        if joint not in section.data:
            out.append(Hold(0.0))
            continue
        where = f"{top.where}: reference.{joint}"
        kind = _Table(section.data[joint], where, all_fields).text("type", choices=tuple(REFERENCE_TYPES))
        cls, keys = REFERENCE_TYPES[kind]
        table = _Table(section.data[joint], where, ("type",) + keys)
        args = {k: tuple(table.numbers(k)) if k in ("times", "positions")
                else table.number(k, 0.0 if k in OPTIONAL_REFERENCE else _REQUIRED) for k in keys}
        try:
            ref = cls(**args)
        except ValueError as error:
            _wrap(table, error)
        q, qd, _ = ref.evaluate(t)
        lo, hi, vmax = limits["q_min"][i], limits["q_max"][i], limits["qd_max"][i]
        if q.min() < lo or q.max() > hi:
            k = int(np.argmax((q < lo) | (q > hi)))
            raise ScenarioError(f"{where}: leaves the joint range [{lo:g}, {hi:g}] rad "
                                f"(q_d = {q[k]:.4g} rad at t = {t[k]:g} s)")
        if np.abs(qd).max() > vmax:
            k = int(np.argmax(np.abs(qd)))
            raise ScenarioError(f"{where}: exceeds the joint's speed limit qd_max = {vmax:g} rad/s "
                                f"(qd_d = {qd[k]:.4g} rad/s at t = {t[k]:g} s)")
        out.append(ref)
    return tuple(out)


def _fault(data: dict, where: str, joints, duration: float, default_id: str, cli: bool = False) -> Fault:
    """One fault table, from the file or from parse_fault_spec, checked -> Fault."""
    kind_of = _Table(data, where, ACTUATOR_KEYS + SENSOR_KEYS).text("type", choices=("actuator", "sensor"))
    actuator = kind_of == "actuator"
    table = _Table(data, where, ACTUATOR_KEYS if actuator else SENSOR_KEYS)
    args = {"joint": table.joint("joint", joints), "t0": table.number("t0", low=0)}
    if args["t0"] >= duration:
        table.fail("t0", f"{args['t0']:g} s is not before the end of the run (duration {duration:g} s)")
    if actuator:
        args["kind"] = table.text("kind", choices=actuator_faults.KINDS)
        args["magnitude"] = table.number("magnitude")
        if table.has("growth"):
            args["growth"] = table.text("growth", choices=actuator_faults.GROWTHS)
        if table.has("intervals"):
            pairs = table.data["intervals"]
            if not (isinstance(pairs, list) and all(isinstance(p, list) and len(p) == 2 for p in pairs)):
                table.fail("intervals", "must be a list of [start, end] pairs")
            args["intervals"] = tuple(tuple(_Table({"intervals": v}, where, ["intervals"]).number("intervals")
                                            for v in p) for p in pairs)
    else:
        args["encoder"] = table.text("encoder", choices=sensor_faults.ENCODERS)
        args["kind"] = table.text("kind", choices=sensor_faults.KINDS)
        args["magnitude"] = table.number("magnitude", 0.0)
    for name in ("time_constant", "period", "duty", "t_end") if actuator else ("period", "duty", "t_end"):
        if table.has(name):
            args[name] = table.number(name)
    try:
        model = (ActuatorFault if actuator else SensorFault)(**args)
    except ValueError as error:
        _wrap(table, error)
    return Fault(table.text("id", default_id), joints[args["joint"]], model, cli)


FAULT_SPEC_HEADS = {"actuator": ("type", "joint", "kind"), "sensor": ("type", "joint", "encoder", "kind")}
FAULT_SPEC_ALIASES = {"t": "t0", "mag": "magnitude", "end": "t_end", "tau": "time_constant"}
FAULT_SPEC_TEXT = ("growth", "id")


def parse_fault_spec(spec: str) -> dict:
    """'actuator:elbow:abrupt:t=8:mag=5' or 'sensor:waist:primary:offset:t=5:mag=0.3' -> the
    table a [[faults]] entry holds (aliases t, mag, end, tau; any other field by its name).
    The fields are checked by the one fault validator that also reads the files."""
    where = f"--fault {spec!r}"
    parts = [p.strip() for p in spec.split(":")]
    positional = list(itertools.takewhile(lambda p: "=" not in p, parts))
    if not positional or positional[0] not in FAULT_SPEC_HEADS:
        raise ScenarioError(f"{where}: must start with 'actuator:' or 'sensor:'")
    heads = FAULT_SPEC_HEADS[positional[0]]
    named = parts[len(positional):]
    if len(positional) != len(heads) or any("=" not in p for p in named):
        raise ScenarioError(f"{where}: expected {':'.join(heads)}:key=value...")
    table: dict = dict(zip(heads, positional))
    for item in named:
        key, _, value = (s.strip() for s in item.partition("="))
        key = FAULT_SPEC_ALIASES.get(key, key)
        if key in table:
            raise ScenarioError(f"{where}: field {key!r} given twice")
        if key in FAULT_SPEC_TEXT:
            table[key] = value
            continue
        try:
            table[key] = float(value)
        except ValueError:
            raise ScenarioError(f"{where}: field {key!r}: must be a number, got {value!r}") from None
    return table


COMPARE_KEYS = ("ftc", "faults", "friction", "loop") + FLAGS
_SWITCH = {"on": True, "true": True, "yes": True, "off": False, "false": False, "no": False}


def compare_variants(specs: Sequence[str]) -> list[dict]:
    """['ftc=on,off', 'friction=on,off'] -> variant tables for their product, labelled
    'ftc=on friction=off'.  ftc switches adapt_f and sensor_ftc together (off: the nominal
    backstepping law, and the primary encoder always feeds back)."""
    axes = []
    for spec in specs:
        key, sep, values = (s.strip() for s in spec.partition("="))
        where = f"--compare {spec!r}"
        if not sep or key not in COMPARE_KEYS:
            raise ScenarioError(f"{where}: expected KEY=VALUE,VALUE with KEY one of "
                                f"{', '.join(COMPARE_KEYS)}")
        options = []
        for value in (v.strip() for v in values.split(",")):
            if key == "loop":
                if value not in LOOPS:
                    raise ScenarioError(f"{where}: loop must be one of {', '.join(LOOPS)}, got {value!r}")
                options.append((f"loop={value}", {"loop": value}))
            elif value.lower() in _SWITCH:
                on = _SWITCH[value.lower()]
                options.append((f"{key}={'on' if on else 'off'}",
                                {"adapt_f": on, "sensor_ftc": on} if key == "ftc" else {key: on}))
            else:
                raise ScenarioError(f"{where}: values must be on or off, got {value!r}")
        axes.append(options)
    tables = []
    for combo in itertools.product(*axes):
        table = {"label": " ".join(label for label, _ in combo)}
        for _, fields in combo:
            table.update(fields)
        tables.append(table)
    return tables


def _variant(data, where: str, base: dict, faults: list[Fault]) -> Variant:
    """A [[variants]] table (or a --compare one) over the base configuration."""
    table = _Table(data, where, VARIANT_KEYS)
    label = table.text("label")
    if not LABEL.match(label):
        table.fail("label", f"letters, digits, spaces and _=+.()- only, got {label!r}")
    loop = table.text("loop", base["loop"], LOOPS)
    selected = table.data.get("faults", True)
    own = [f for f in faults if not f.cli]
    if isinstance(selected, bool):
        chosen = own if selected else []
    elif isinstance(selected, list) and all(isinstance(s, str) for s in selected):
        by_id = {f.id: f for f in own}
        for s in selected:
            if s not in by_id:
                table.fail("faults", f"unknown fault id {s!r} (ids: {', '.join(by_id)})")
        chosen = [by_id[s] for s in selected]
    else:
        table.fail("faults", f"must be true, false or a list of fault ids, got {_show(selected)}")
    if selected is not False and selected != []:     # --fault: into every faulty variant that has
        chosen += [f for f in faults if f.cli and (loop == "tick" or not f.is_sensor)]   # the sensor
    friction = table.boolean("friction", base["friction"])
    flags = {k: table.boolean(k, base[k]) for k in FLAGS}
    if not table.has("friction_comp"):       # friction ignored: in the controller's model too
        flags["friction_comp"] = base["friction_comp"] and friction
    if loop == "controller" and any(f.is_sensor for f in chosen):
        table.fail("loop", "'controller' has no encoders to fault: sensor faults need loop = 'tick'")
    return Variant(label, loop, friction, flags, tuple(chosen))


def _focus(top: _Table, joints, references, faults) -> tuple[int, ...]:
    """The joints the plots and tables show: `focus`, else the faulted and moving joints."""
    if top.has("focus"):
        names = top.data["focus"]
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            top.fail("focus", "must be a non-empty list of joint names")
        for name in names:
            if name not in joints:
                top.fail("focus", f"unknown joint {name!r} (joints: {', '.join(joints)})")
        return tuple(joints.index(n) for n in names)
    picked = {joints.index(f.joint) for f in faults} | {i for i, r in enumerate(references)
                                                        if not isinstance(r, Hold)}
    return tuple(sorted(picked)) or (0,)


def _claims(top: _Table, data, joints, labels) -> tuple:
    """[[claims]], checked against the metric names and (unless --compare) the variant labels."""
    from .metrics import JOINT_METRICS

    raw = data.get("claims", [])
    if not isinstance(raw, list):
        top.fail("claims", "must be an array of tables ([[claims]])")
    out = []
    for k, entry in enumerate(raw):
        table = _Table(entry, f"{top.where}: claims[{k}]", CLAIM_KEYS)
        claim = {"text": table.text("text"), "variant": table.text("variant"),
                 "joint": joints[table.joint("joint", joints)], "metric": table.text("metric")}
        if claim["metric"] not in JOINT_METRICS:
            table.fail("metric", f"unknown metric {claim['metric']!r} (metrics: {', '.join(JOINT_METRICS)})")
        if table.has("versus"):
            claim["versus"] = table.text("versus")
        for key in ("variant", "versus"):
            if key in claim and labels is not None and claim[key] not in labels:
                table.fail(key, f"unknown variant {claim[key]!r} (variants: {', '.join(labels)})")
        for key in ("min", "max"):
            if table.has(key):
                claim[key] = table.number(key)
        if table.has("equals"):
            if not isinstance(table.data["equals"], (str, bool, int, float)):
                table.fail("equals", f"must be a string, boolean or number, got "
                                     f"{_show(table.data['equals'])}")
            claim["equals"] = table.data["equals"]
        if table.has("never"):
            claim["never"] = table.boolean("never")
        if table.has("baseline"):
            claim["baseline"] = table.boolean("baseline")
        if table.has("checks"):
            claim["checks"] = table.text("checks")
        if table.has("known_issue"):
            claim["known_issue"] = table.text("known_issue")
        if not any(k in claim for k in ("min", "max", "equals", "never")):
            table.fail("min", "a claim needs min, max, equals or never")
        out.append(claim)
    return tuple(out)


# --- running ---------------------------------------------------------------------------------

@dataclass
class Run:
    variant: Variant
    result: object       # FtcResult (loop "tick") or SimulationResult (loop "controller")
    wall_time: float


_ROBOTS: dict = {}
_GAINS: dict = {}


def robot_for(scenario: Scenario):
    """The scenario's robot, loaded (compiled) once per process."""
    from .robot import load as load_robot

    if scenario.robot not in _ROBOTS:
        _ROBOTS[scenario.robot] = load_robot(scenario.robot)
    return _ROBOTS[scenario.robot]


def controller_gains(robot, scenario: Scenario):
    """gains_for_bandwidth(robot, bandwidth, dt), once per robot, bandwidth and period."""
    from .design import gains_for_bandwidth

    key = (robot.name, tuple(scenario.bandwidth), scenario.dt)
    if key not in _GAINS:
        try:
            _GAINS[key] = gains_for_bandwidth(robot, scenario.bandwidth, dt=scenario.dt)
        except ValueError as error:
            where = _display(scenario.path)
            raise ScenarioError(f"{where}: controller: field 'bandwidth': {error}") from None
    return _GAINS[key]


def run_variant(robot, scenario: Scenario, variant: Variant) -> Run:
    from .design import tick_params
    from .simulate import simulate, simulate_ftc

    flags, s = variant.flags, scenario.sensing
    controller = controller_gains(robot, scenario).with_(
        adapt_f=flags["adapt_f"], adapt_rho=flags["adapt_rho"], friction_comp=flags["friction_comp"],
        gamma_rho=scenario.gamma_rho if flags["adapt_rho"] else 0.0)
    actuator = [f.model for f in variant.faults if not f.is_sensor]
    start = time.perf_counter()
    if variant.loop == "tick":
        params = tick_params(robot, controller, threshold=scenario.threshold, sensor_ftc=flags["sensor_ftc"])
        result = simulate_ftc(robot, scenario.references, scenario.duration, params, dt=scenario.dt,
                              faults=actuator, sensor_faults=[f.model for f in variant.faults if f.is_sensor],
                              friction=variant.friction, q_quantum=s["q_quantum"], noise_std=s["noise_std"],
                              seed=s["seed"])
    else:
        result = simulate(robot, scenario.references, scenario.duration, controller, dt=scenario.dt,
                          faults=actuator, friction=variant.friction, q_quantum=s["q_quantum"],
                          q_noise_std=s["noise_std"], v_noise_std=s["velocity_noise_std"], seed=s["seed"])
    return Run(variant, result, time.perf_counter() - start)


def run(scenario: Scenario, progress: Callable[[str], None] | None = None, robot=None) -> list[Run]:
    """Simulate every variant; progress (if given) gets one line per variant."""
    robot = robot or robot_for(scenario)
    if tuple(robot.joint_names) != scenario.joints:
        raise ScenarioError(f"{_display(scenario.path)}: field 'robot': {robot.name!r} has other joints")
    runs = []
    for k, variant in enumerate(scenario.variants, 1):
        runs.append(run_variant(robot, scenario, variant))
        if progress:
            progress(f"[{scenario.name}] variant {k}/{len(scenario.variants)} '{variant.label}' "
                     f"({variant.loop}, {scenario.duration:g} s simulated): {runs[-1].wall_time:.2f} s")
    return runs
