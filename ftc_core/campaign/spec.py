"""A campaign SPEC.toml -> a validated Campaign.

The whole file is checked before anything runs; a bad one raises CampaignError with one line
naming the file and the field (ftc_input.Table, the reader of every input file, does the field
checks), e.g.
    campaigns/bad.toml: classes.sensor_offset: field 'magnitude': must be an array of 2 numbers, got ...
campaigns/ed7220c.toml is a commented example of every key.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ftc_input import InputError, Table, read_toml
from ftc_input import describe as describe_value

from .. import locate
from ..faults import ACTUATOR
from ..sensor_faults import SENSOR
from ..design import ENCODER_COUNTS_PER_DEGREE, ENCODER_NOISE
from ..scenario.schema import CONTROLLER_KEYS, display, run_size
from ..scenario.schema import robot as read_robot
from ..scenario.variants import LABEL



def _kinds(registry) -> tuple:
    """The registry's kinds a campaign may draw, in their campaign order."""
    offered = [k for k in registry if k.campaign is not None]
    return tuple(k.name for k in sorted(offered, key=lambda k: k.campaign.rank))   # stable: ties by registration


def fault_classes() -> dict:
    """{class name ("actuator_abrupt", "sensor_offset", ...): its kind}, read from the fault
    kinds' registries now: the classes, their magnitude units, ranges and signs."""
    return {f"{registry.type}_{name}": registry[name] for registry in (ACTUATOR, SENSOR) for name in _kinds(registry)}


def magnitude_unit(kind) -> str | None:
    """What a class's magnitude means; None for kinds without one (stuck, NaN, dropouts)."""
    field = kind.magnitude_field()
    return None if field is None else kind.campaign.unit or field.unit


def signed(kind) -> bool:
    return kind.magnitude_field() is not None if kind.campaign.signed is None else kind.campaign.signed


def __getattr__(name):
    """The tables of the shipped classes, as they were before the registry (read when asked)."""
    classes = fault_classes()
    tables = {"ACTUATOR_CLASSES": lambda: _kinds(ACTUATOR), "SENSOR_CLASSES": lambda: _kinds(SENSOR),
              "CLASSES": lambda: tuple(classes),
              "MAGNITUDE_UNIT": lambda: {c: magnitude_unit(k) for c, k in classes.items() if magnitude_unit(k)},
              "CLASS_RANGES": lambda: {c: dict(k.campaign.ranges) for c, k in classes.items() if k.campaign.ranges},
              "SIGNED": lambda: {c for c, k in classes.items() if signed(k)}}
    if name in tables:
        return tables[name]()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


MOTIONS = ("sinusoid", "waypoints", "hold")
ENCODERS = ("primary", "backup")

TOP_KEYS = ("title", "robot", "duration", "dt", "runs", "seed", "fault_free_fraction", "friction", "joints",
            "encoders", "onset", "classes", "motion", "sensing", "model_error", "detection", "configs")
MOTION_KEYS = ("range",) + MOTIONS
MOTION_TABLE_KEYS = {"sinusoid": ("weight", "frequency", "speed", "ramp"),
                     "waypoints": ("weight", "speed", "dwell"), "hold": ("weight",)}
SENSING_KEYS = ("counts_per_degree", "noise_std")
MODEL_ERROR_KEYS = ("mass", "inertia", "friction")
DETECTION_KEYS = ("visible_error", "visible_time", "diverged", "isolable_torque", "chatter_window")
CONFIG_KEYS = ("label",) + CONTROLLER_KEYS


class CampaignError(InputError):
    """A campaign that cannot run; the message is one line naming the file and the field."""


def _Table(data, where: str, allowed) -> Table:
    return Table(data, where, allowed, CampaignError)


def _range(table: _Table, key: str, default=None, low: float | None = None, high: float | None = None):
    """[lo, hi] with lo <= hi, both finite (and within [low, high])."""
    if default is not None and not table.has(key):
        return tuple(default)
    pair = table.numbers(key, size=2)
    lo, hi = float(pair[0]), float(pair[1])
    if lo > hi:
        table.fail(key, f"must be [low, high] with low <= high, got [{lo:g}, {hi:g}]")
    if low is not None and lo < low:
        table.fail(key, f"must be >= {low:g}, got [{lo:g}, {hi:g}]")
    if high is not None and hi > high:
        table.fail(key, f"must be <= {high:g}, got [{lo:g}, {hi:g}]")
    return lo, hi


def _count(table: _Table, key: str, default: int, low: int) -> int:
    value = table.data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        table.fail(key, f"must be an integer >= {low}, got {describe_value(value)}")
    return value


@dataclass(frozen=True)
class FaultClass:
    name: str                 # one of fault_classes()
    weight: float
    magnitude: tuple          # (lo, hi) in magnitude_unit, or () for classes without one
    signed: bool              # draw the sign at random
    ranges: dict              # time_constant / period / duty: (lo, hi)

    @property
    def actuator(self) -> bool:
        return self.name.startswith("actuator_")

    @property
    def kind(self) -> str:
        return self.name.split("_", 1)[1]

    @property
    def kind_class(self):
        return fault_classes()[self.name]


@dataclass(frozen=True)
class Config:
    """One controller configuration (the scenario files' [controller] keys)."""

    label: str
    bandwidth: tuple
    threshold: tuple | None      # None: derived from the encoders (design.tick_params)
    adapt_f: bool
    adapt_rho: bool
    gamma_rho: float
    friction_comp: bool
    sensor_ftc: bool
    paper_ftc: bool = False      # the paper's super-twisting observers and 0.22 rad thresholds


@dataclass(frozen=True)
class Campaign:
    path: str
    title: str
    robot: str                # its generated folder
    robot_name: str           # as the file names it
    joint_names: tuple
    limits: dict              # q_min, q_max, qd_max, tau_max: tuples per joint
    duration: float
    dt: float
    runs: int                 # default --runs
    seed: int                 # default --seed
    fault_free_fraction: float
    friction: bool
    joints: tuple             # indices the faults go on
    encoders: tuple
    onset: tuple              # (lo, hi) s
    classes: tuple            # FaultClass, weight > 0 only
    motion_range: float       # motions stay in this central fraction of each joint's range
    motions: dict             # name -> {"weight", ...ranges}
    q_quantum: float
    noise_std: float
    model_error: dict         # mass, inertia, friction: relative half-widths
    detection: dict           # visible_error, visible_time, diverged, isolable_torque, chatter_window
    configs: tuple            # Config

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))


def builtin_names() -> list[str]:
    return locate.campaign_names()


def resolve(name_or_path) -> Path:
    """A built-in campaign's name (ed7220c) or a path to a TOML file."""
    text = str(name_or_path)
    path = Path(text)
    if path.suffix == ".toml" or path.exists():
        return path
    builtin = locate.campaign_dir() / f"{text}.toml"
    if not builtin.is_file():
        raise CampaignError("", None, f"unknown campaign {text!r} (built-in: "
                                      f"{', '.join(builtin_names()) or 'none found'}; or a path to a .toml file)")
    return builtin


def load(path) -> Campaign:
    """Read and validate a campaign SPEC.

    Parameters
    ----------
    path : str or Path
        The TOML file.

    Returns
    -------
    Campaign
        Raises CampaignError (file, field, message) on a bad SPEC.
    """
    path = Path(path)
    where = display(path)
    if not path.is_file():
        raise CampaignError(where, None, "no such campaign file")
    data, _ = read_toml(path, where, CampaignError)
    return _campaign(data, path, where)


def _campaign(data: dict, path: Path, where: str) -> Campaign:
    top = _Table(data, where, TOP_KEYS)
    robot_name, robot, manifest = read_robot(top, path, ())
    names = tuple(j["name"] for j in manifest["joints"])
    limits = {k: tuple(float(j[k]) for j in manifest["joints"]) for k in ("q_min", "q_max", "qd_max", "tau_max")}
    duration, dt = run_size(top)            # the scenarios' limits: dt, and ticks per run
    onset = _range(top, "onset", low=0)
    if onset[1] >= duration:
        top.fail("onset", f"must end before the run does ({duration:g} s), got [{onset[0]:g}, {onset[1]:g}]")
    fraction = top.number("fault_free_fraction", 0.1, low=0)
    if fraction > 1:
        top.fail("fault_free_fraction", f"must be <= 1, got {fraction:g}")
    return Campaign(
        path=where, title=top.text("title"), robot=robot, robot_name=robot_name, joint_names=names, limits=limits,
        duration=duration, dt=dt, runs=check_runs(_count(top, "runs", 1000, 1), where, "runs"),
        seed=_count(top, "seed", 1, 0),
        fault_free_fraction=fraction, friction=top.boolean("friction", True),
        joints=_joints(top, names), encoders=_encoders(top), onset=onset,
        classes=_classes(top, fraction, dt), motion_range=_motion_range(top), motions=_motions(top),
        **_sensing(top), model_error=_model_error(top, manifest), detection=_detection(top, duration, dt),
        configs=_configs(top, data, len(names)))


def _joints(top: _Table, names) -> tuple:
    if not top.has("joints"):
        return tuple(range(len(names)))
    chosen = top.data["joints"]
    if not isinstance(chosen, list) or not chosen or not all(isinstance(n, str) for n in chosen):
        top.fail("joints", f"must be a non-empty list of joint names, got {describe_value(chosen)}")
    for name in chosen:
        if name not in names:
            top.fail("joints", f"unknown joint {name!r} (joints: {', '.join(names)})")
    if len(set(chosen)) != len(chosen):
        top.fail("joints", "lists a joint twice")
    return tuple(names.index(n) for n in chosen)


def _encoders(top: _Table) -> tuple:
    chosen = top.data.get("encoders", list(ENCODERS))
    if not isinstance(chosen, list) or not chosen or any(e not in ENCODERS for e in chosen) \
            or len(set(chosen)) != len(chosen):
        top.fail("encoders", f"must be a non-empty list of distinct 'primary', 'backup', got {chosen!r}")
    return tuple(chosen)


def _magnitude(table: _Table, kind, sign: bool) -> tuple:
    """The magnitude range, within the campaign's bound (a fraction of tau_max, rho), else the
    scenario loader's bounds of the kind's field, on both sides when the sign is drawn (a gain
    of -m must stay >= -1)."""
    if kind.campaign.high is not None:
        return _range(table, "magnitude", low=0, high=kind.campaign.high)
    lo, hi = _range(table, "magnitude", low=0)
    field = kind.magnitude_field()
    if field.high is not None and hi > field.high:
        table.fail("magnitude", f"must be <= {field.high:g}, got [{lo:g}, {hi:g}]")
    if sign and isinstance(field.low, float) and -hi < field.low:
        table.fail("magnitude", f"must be <= {-field.low:g} with a random sign (a {kind.name} fault is >= "
                                f"{field.low:g}), got [{lo:g}, {hi:g}]")
    return lo, hi


def _classes(top: _Table, fault_free_fraction: float, dt: float) -> tuple:
    classes = fault_classes()
    section = top.table("classes", tuple(classes), {})
    out = []
    for name, kind in classes.items():
        if name not in section.data:
            continue
        unit, ranges_default = magnitude_unit(kind), kind.campaign.ranges
        allowed = ("weight", "signed") + (("magnitude",) if unit else ()) + tuple(ranges_default)
        table = _Table(section.data[name], f"{section.where}.{name}", allowed)
        weight = table.number("weight", 1.0, low=0)
        given = table.data.get("signed", signed(kind))      # checked below, after the ranges, as it was
        magnitude = ()
        if unit:
            magnitude = _magnitude(table, kind, given if isinstance(given, bool) else signed(kind))
        fields = {f.name: f for f in kind.field_objects()}
        ranges = {}
        for key, default in ranges_default.items():
            ranges[key] = _range(table, key, default, low=0, high=1 if key == "duty" else None)
            if ranges[key][0] <= 0:
                table.fail(key, f"must be > 0, got [{ranges[key][0]:g}, {ranges[key][1]:g}]")
            if key in fields and fields[key].low == "dt" and ranges[key][0] < dt:
                table.fail(key, f"must be >= the servo period {dt:g} s, got [{ranges[key][0]:g}, {ranges[key][1]:g}]")
        sign = table.boolean("signed", signed(kind))
        if sign and not signed(kind):
            table.fail("signed", f"{name} has no sign")
        if weight > 0:
            out.append(FaultClass(name, weight, magnitude, sign, ranges))
    if not out and fault_free_fraction < 1:
        section.fail(next(iter(classes)), "no fault class with a weight > 0 (or set fault_free_fraction = 1)")
    return tuple(out)


def _motion_range(top: _Table) -> float:
    section = top.table("motion", MOTION_KEYS, {})
    value = section.number("range", 0.8, above=0)
    if value > 1:
        section.fail("range", f"must be <= 1 (a fraction of each joint's range), got {value:g}")
    return value


def _motions(top: _Table) -> dict:
    section = top.table("motion", MOTION_KEYS, {})
    out = {}
    for name in MOTIONS:
        if name not in section.data:
            continue
        table = _Table(section.data[name], f"{section.where}.{name}", MOTION_TABLE_KEYS[name])
        entry = {"weight": table.number("weight", 1.0, low=0)}
        if name == "sinusoid":
            entry["frequency"] = _range(table, "frequency", (0.1, 1.0), low=0)
            entry["ramp"] = table.number("ramp", 1.0, above=0)
        if name in ("sinusoid", "waypoints"):
            entry["speed"] = _range(table, "speed", (0.1, 0.8), low=0, high=1)
            if entry["speed"][0] <= 0:
                table.fail("speed", "must be > 0 (a fraction of qd_max)")
        if name == "waypoints":
            entry["dwell"] = _range(table, "dwell", (0.0, 1.0), low=0)
        if entry["weight"] > 0:
            out[name] = entry
    if not out:
        section.fail("sinusoid", "no motion with a weight > 0")
    return out


def _sensing(top: _Table) -> dict:
    table = top.table("sensing", SENSING_KEYS, {})
    counts = table.number("counts_per_degree", ENCODER_COUNTS_PER_DEGREE, low=0)
    return {"q_quantum": float(np.radians(1.0 / counts)) if counts > 0 else 0.0,
            "noise_std": table.number("noise_std", ENCODER_NOISE, low=0)}


def _model_error(top: _Table, manifest: dict) -> dict:
    table = top.table("model_error", MODEL_ERROR_KEYS, {})
    out = {}
    for key in MODEL_ERROR_KEYS:
        out[key] = table.number(key, 0.0, low=0)
        if out[key] >= 1:
            table.fail(key, f"must be < 1 (a relative perturbation), got {out[key]:g}")
        if out[key] and f"{manifest['robot']}_uncertain_plant_step" not in manifest["functions"]:
            table.fail(key, f"{manifest['robot']} has no uncertain_plant_step (recursive dynamics): "
                            "model error needs the Lagrangian formulation")
    return out


def _detection(top: _Table, duration: float, dt: float) -> dict:
    table = top.table("detection", DETECTION_KEYS, {})
    out = {"visible_error": table.number("visible_error", 0.01, above=0),
           "visible_time": table.number("visible_time", 0.02, above=0),
           "diverged": table.number("diverged", 0.5, above=0),
           "isolable_torque": table.number("isolable_torque", 0.02, above=0),
           "chatter_window": table.number("chatter_window", 0.02, above=0)}
    # windows within the run (a longer one costs a run time for nothing and means nothing), and
    # a moving average over at least two ticks: over one it is the torque itself, chatter 0
    if out["visible_time"] > duration:
        table.fail("visible_time", f"must be <= the run ({duration:g} s), got {out['visible_time']:g}")
    if not 2 * dt <= out["chatter_window"] <= duration:
        table.fail("chatter_window", f"must be in [{2 * dt:g}, {duration:g}] s (two ticks to the run), "
                                     f"got {out['chatter_window']:g}")
    return out


def _configs(top: _Table, data: dict, n: int) -> tuple:
    raw = data.get("configs", [{"label": "default"}])
    if not isinstance(raw, list) or not raw:
        top.fail("configs", "must be a non-empty array of tables ([[configs]])")
    out = []
    for k, entry in enumerate(raw):
        table = _Table(entry, f"{top.where}: configs[{k}]", CONFIG_KEYS)
        label = table.text("label")
        if not LABEL.match(label):
            table.fail("label", f"letters, digits, spaces and _=+.()- only, got {label!r}")
        out.append(Config(
            label=label,
            bandwidth=tuple(table.numbers("bandwidth", np.full(n, 60.0), size=n, scalar_ok=True, above=0)),
            threshold=(tuple(table.numbers("threshold", size=n, scalar_ok=True, above=0))
                       if table.has("threshold") else None),
            adapt_f=table.boolean("adapt_f", True), adapt_rho=table.boolean("adapt_rho", False),
            gamma_rho=table.number("gamma_rho", 10.0, low=0), friction_comp=table.boolean("friction_comp", True),
            sensor_ftc=table.boolean("sensor_ftc", True), paper_ftc=table.boolean("paper_ftc", False)))
    labels = [c.label for c in out]
    if len(set(labels)) != len(labels):
        top.fail("configs", f"duplicate label {next(l for l in labels if labels.count(l) > 1)!r}")
    return tuple(out)


# The summary holds every row in memory at once (about 20 kB of Python objects a run, 2 GB at
# the limit); 100,000 runs of 10 s are 48 min on 2 cores.
MAX_RUNS = 100_000


def check_runs(value: int, where: str = "--runs", field: str | None = None) -> int:
    if not 1 <= value <= MAX_RUNS:
        raise CampaignError(where, field, f"must be in [1, {MAX_RUNS}], got {value}")
    return value


def describe(campaign: Campaign) -> dict:
    """The campaign's settings as JSON (summary.json's "campaign")."""
    return {"file": campaign.path, "title": campaign.title, "robot": campaign.robot_name,
            "duration": campaign.duration, "dt": campaign.dt, "fault_free_fraction": campaign.fault_free_fraction,
            "friction": campaign.friction, "joints": [campaign.joint_names[j] for j in campaign.joints],
            "encoders": list(campaign.encoders), "onset": list(campaign.onset),
            "classes": {c.name: {"weight": c.weight, "magnitude": list(c.magnitude),
                                 "unit": magnitude_unit(c.kind_class), "signed": c.signed,
                                 **{k: list(v) for k, v in c.ranges.items()}} for c in campaign.classes},
            "motion": {"range": campaign.motion_range,
                       **{k: {kk: (list(vv) if isinstance(vv, tuple) else vv) for kk, vv in v.items()}
                          for k, v in campaign.motions.items()}},
            "q_quantum": campaign.q_quantum, "noise_std": campaign.noise_std,
            "model_error": campaign.model_error, "detection": campaign.detection,
            "configs": [c.__dict__ | {"bandwidth": list(c.bandwidth), "threshold": None if c.threshold is None else list(c.threshold)}
                        for c in campaign.configs]}
