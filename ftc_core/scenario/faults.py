"""A scenario's faults: [[faults]] tables and --fault specs, read by one validator.

The fault kinds' registries (fault_kinds: faults.ACTUATOR, sensor_faults.SENSOR) declare, per
fault type and kind, the fields that apply (a field of another kind is an error), their units
and bounds; the loader, and the CLI's --help, read them.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

from ftc_input import Table

from .. import fault_kinds
from .. import sensor_faults
from ..faults import ACTUATOR, ADDITIVE_LIMIT, ActuatorFault  # noqa: F401 (ADDITIVE_LIMIT: was defined here)
from ..sensor_faults import SENSOR, SensorFault
from .schema import ScenarioError

COMMON_FIELDS = {"actuator": ("type", "id", "joint", "kind", "t0", "t_end"),
                 "sensor": ("type", "id", "joint", "encoder", "kind", "t0", "t_end")}
REGISTRIES = {"actuator": ACTUATOR, "sensor": SENSOR}
MODELS = {"actuator": ActuatorFault, "sensor": SensorFault}
FAULT_SPEC_HEADS = {"actuator": ("type", "joint", "kind"), "sensor": ("type", "joint", "encoder", "kind")}
COMMON_ALIASES = {"t": "t0", "end": "t_end"}
FAULT_SPEC_TEXT = ("id",)      # and every text field of the kinds
# the order fields are read (and their errors found) in; a kind's own fields come after these
READ_ORDER = ("magnitude", "growth", "time_constant", "t_end", "period", "duty", "intervals")


def kind_fields() -> dict:
    """{type: {kind: its field names}} from the registries, now."""
    return {kind_of: {k.name: k.field_names() for k in registry} for kind_of, registry in REGISTRIES.items()}


def magnitudes() -> dict:
    """{(type, kind): (unit, low, high)} of the kinds with a magnitude; low, high None: within
    +-ADDITIVE_LIMIT tau_max of the joint (the table this module had before the registry)."""
    return {(kind_of, k.name): (m.unit, None, None) if m.scale == "tau_max" else (m.unit, m.low, m.high)
            for kind_of, registry in REGISTRIES.items() for k in registry if (m := k.magnitude_field())}


def __getattr__(name):
    if name == "KIND_FIELDS":        # the registries' kinds and fields when asked
        return kind_fields()
    if name == "MAGNITUDE":
        return magnitudes()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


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

    def active(self, t):
        """Where (on the time grid t) the fault is on: its edges are where this switches."""
        return self.model.kind_class.active(self.model, t)

    def edges(self, t) -> list[tuple[float, bool]]:
        """(instant, switched on?) of every edge on the grid t."""
        return self.model.kind_class.edges(self.model, t)

    def describe(self) -> str:
        return self.model.kind_class.describe(self.model, self.joint)


def kinds_help() -> str:
    """The fault kinds and their fields, for --help."""
    lines = []
    for kind_of, registry in REGISTRIES.items():
        heads = ":".join(h.upper() for h in FAULT_SPEC_HEADS[kind_of][1:])
        lines.append(f"{kind_of} faults, --fault {kind_of}:{heads}:t=T[:key=value...] (every kind: t0 "
                     f"alias t, t_end alias end):")
        for kind in registry:
            described = [f.help() for f in kind.field_objects()]
            lines.append(f"  {kind.name:13s} {', '.join(described) or '(no other fields)'}")
    return "\n".join(lines)


def read_fault(data: dict, where: str, joints, tau_max, duration: float, dt: float, default_id: str,
               cli: bool = False) -> Fault:
    """One fault table, from the file or from parse_fault_spec, checked -> Fault."""
    fields = kind_fields()
    every = tuple(dict.fromkeys(COMMON_FIELDS["actuator"] + COMMON_FIELDS["sensor"]
                                + tuple(f for kinds in fields.values() for fs in kinds.values() for f in fs)))
    first = Table(data, where, every, ScenarioError)
    kind_of = first.text("type", choices=tuple(REGISTRIES))
    registry = REGISTRIES[kind_of]
    kind = registry[first.text("kind", choices=registry.names())]
    own = kind.field_names()
    for key in data:
        if key not in COMMON_FIELDS[kind_of] + own:
            users = [k for k, fs in fields[kind_of].items() if key in fs]
            first.fail(key, f"does not apply to {kind_of} kind {kind.name!r}"
                            + (f" (only to {', '.join(map(repr, users))})" if users else ""))
    table = Table(data, where, COMMON_FIELDS[kind_of] + own, ScenarioError)
    joint = table.choice("joint", joints, "joint")
    args = {"joint": joint, "kind": kind.name, "t0": table.number("t0", low=0)}
    if args["t0"] >= duration:
        table.fail("t0", f"{args['t0']:g} s is not before the end of the run (duration {duration:g} s)")
    declared = {f.name: f for f in kind.field_objects()}
    for name in [n for n in READ_ORDER if n in declared or n == "t_end"] + [n for n in declared if n not in READ_ORDER]:
        if name == "t_end":
            if table.has(name):
                args[name] = table.number(name)
        elif name == "magnitude" or table.has(name) or declared[name].default is fault_kinds.REQUIRED:
            args[name] = _read(table, declared[name], float(tau_max[joint]), dt, where)
    if kind_of == "sensor":
        args["encoder"] = table.text("encoder", choices=sensor_faults.ENCODERS)
    model = table.build(lambda **kw: fault_kinds.build(MODELS[kind_of], registry, **kw), **args)
    return Fault(table.text("id", default_id), joints[joint], model, cli)


def _read(table: Table, f, tau_max: float, dt: float, where: str):
    """One kind field from the table, within its bounds."""
    if f.kind == "text":
        return table.text(f.name, choices=f.choices or None)
    if f.kind == "intervals":
        pairs = table.raw(f.name)
        if not (isinstance(pairs, list) and all(isinstance(p, list) and len(p) == 2 for p in pairs)):
            table.fail(f.name, "must be a list of [start, end] pairs")
        return tuple(Table({f.name: p}, where, (f.name,), ScenarioError).numbers(f.name) for p in pairs)
    low, high = f.bounds(tau_max, dt)
    return table.number(f.name, low=low, high=high)


def parse_fault_spec(spec: str) -> dict:
    """'actuator:elbow:abrupt:t=8:mag=5' or 'sensor:waist:primary:offset:t=5:mag=0.3' -> the
    table a [[faults]] entry holds (aliases t, mag, end, tau; any other field by its name).
    The fields are checked by the one fault validator that also reads the files."""
    where = f"--fault {spec!r}"
    parts = [p.strip() for p in spec.split(":")]
    positional = list(itertools.takewhile(lambda p: "=" not in p, parts))
    if not positional or positional[0] not in FAULT_SPEC_HEADS:
        raise ScenarioError(where, None, "must start with 'actuator:' or 'sensor:'")
    heads = FAULT_SPEC_HEADS[positional[0]]
    named = parts[len(positional):]
    if len(positional) != len(heads) or any("=" not in p for p in named):
        raise ScenarioError(where, None, f"expected {':'.join(heads)}:key=value...")
    table: dict = dict(zip(heads, positional))
    declared = [r.field(n) for r in REGISTRIES.values() for n in r.all_fields()]    # aliases of either type
    aliases = COMMON_ALIASES | {f.alias: f.name for f in declared if f.alias}
    text = FAULT_SPEC_TEXT + tuple(f.name for f in declared if f.kind == "text")
    for item in named:
        key, _, value = (s.strip() for s in item.partition("="))
        key = aliases.get(key, key)
        if key in table:
            raise ScenarioError(where, key, "given twice")
        if key in text:
            table[key] = value
            continue
        try:
            table[key] = float(value)
        except ValueError:
            raise ScenarioError(where, key, f"must be a number, got {value!r}") from None
    return table
