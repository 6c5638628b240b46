"""A scenario's faults: [[faults]] tables and --fault specs, read by one validator.

KIND_FIELDS declares, per fault type and kind, the fields that apply (a field of another
kind is an error) and MAGNITUDE what its magnitude means and how large it may be; the CLI's
--help is written from the same tables.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from ftc_input import Table

from .. import faults as actuator_faults
from .. import sensor_faults
from ..faults import ActuatorFault
from ..sensor_faults import SensorFault
from .schema import ScenarioError

COMMON_FIELDS = {"actuator": ("type", "id", "joint", "kind", "t0", "t_end"),
                 "sensor": ("type", "id", "joint", "encoder", "kind", "t0", "t_end")}
KIND_FIELDS = {
    "actuator": {"abrupt": ("magnitude",), "incipient": ("magnitude", "growth", "time_constant"),
                 "intermittent": ("magnitude", "period", "duty", "intervals"), "loe": ("magnitude",)},
    "sensor": {"offset": ("magnitude",), "drift": ("magnitude",), "spikes": ("magnitude", "period", "duty"),
               "dropouts": ("period", "duty"), "stuck": (), "gain": ("magnitude",), "nan": (),
               "out_of_range": ("magnitude",)},
}
assert tuple(KIND_FIELDS["actuator"]) == actuator_faults.KINDS and tuple(KIND_FIELDS["sensor"]) == sensor_faults.KINDS
ADDITIVE_LIMIT = 10.0            # |additive actuator fault| <= 10 tau_max of its joint
# (type, kind) -> (unit, low, high); None: scaled by the joint's tau_max
MAGNITUDE = {
    ("actuator", "abrupt"): ("N m", None, None), ("actuator", "incipient"): ("N m", None, None),
    ("actuator", "intermittent"): ("N m", None, None), ("actuator", "loe"): ("rho, [0, 1)", 0.0, 1.0),
    ("sensor", "offset"): ("rad", -2 * math.pi, 2 * math.pi), ("sensor", "drift"): ("rad/s", -10.0, 10.0),
    ("sensor", "spikes"): ("rad", -2 * math.pi, 2 * math.pi), ("sensor", "gain"): ("relative", -1.0, 10.0),
    ("sensor", "out_of_range"): ("rad", -100.0, 100.0),
}
FAULT_SPEC_HEADS = {"actuator": ("type", "joint", "kind"), "sensor": ("type", "joint", "encoder", "kind")}
FAULT_SPEC_ALIASES = {"t": "t0", "mag": "magnitude", "end": "t_end", "tau": "time_constant"}
FAULT_SPEC_TEXT = ("growth", "id")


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
        m = self.model
        if self.is_sensor:
            return m.active(t)
        if m.kind == "intermittent":
            return m.profile(t) != 0
        return (t >= m.t0) & (t < m.t_end)

    def describe(self) -> str:
        m = self.model
        if self.is_sensor:
            unit = {"drift": " rad/s", "gain": " (relative)"}.get(m.kind, " rad")
            size = f" {m.magnitude:g}{unit}" if "magnitude" in KIND_FIELDS["sensor"][m.kind] else ""
            return f"sensor {self.joint} {m.encoder} {m.kind}{size} at {m.t0:g} s"
        unit = "" if m.kind == "loe" else " N m"
        return f"actuator {self.joint} {m.kind} {m.magnitude:g}{unit} at {m.t0:g} s"


def kinds_help() -> str:
    """The fault kinds and their fields, for --help."""
    lines = []
    for kind_of, kinds in KIND_FIELDS.items():
        heads = ":".join(h.upper() for h in FAULT_SPEC_HEADS[kind_of][1:])
        lines.append(f"{kind_of} faults, --fault {kind_of}:{heads}:t=T[:key=value...] (every kind: t0 "
                     f"alias t, t_end alias end):")
        for kind, fields in kinds.items():
            described = [f"magnitude (mag) [{MAGNITUDE[kind_of, kind][0]}]" if f == "magnitude" else
                         f"{f} (tau)" if f == "time_constant" else f for f in fields]
            lines.append(f"  {kind:13s} {', '.join(described) or '(no other fields)'}")
    return "\n".join(lines)


def read_fault(data: dict, where: str, joints, tau_max, duration: float, dt: float, default_id: str,
               cli: bool = False) -> Fault:
    """One fault table, from the file or from parse_fault_spec, checked -> Fault."""
    every = tuple(dict.fromkeys(COMMON_FIELDS["actuator"] + COMMON_FIELDS["sensor"]
                                + tuple(f for kinds in KIND_FIELDS.values() for fs in kinds.values() for f in fs)))
    first = Table(data, where, every, ScenarioError)
    kind_of = first.text("type", choices=tuple(KIND_FIELDS))
    kind = first.text("kind", choices=tuple(KIND_FIELDS[kind_of]))
    own = KIND_FIELDS[kind_of][kind]
    for key in data:
        if key not in COMMON_FIELDS[kind_of] + own:
            users = [k for k, fs in KIND_FIELDS[kind_of].items() if key in fs]
            first.fail(key, f"does not apply to {kind_of} kind {kind!r}"
                            + (f" (only to {', '.join(map(repr, users))})" if users else ""))
    table = Table(data, where, COMMON_FIELDS[kind_of] + own, ScenarioError)
    joint = table.choice("joint", joints, "joint")
    args = {"joint": joint, "kind": kind, "t0": table.number("t0", low=0)}
    if args["t0"] >= duration:
        table.fail("t0", f"{args['t0']:g} s is not before the end of the run (duration {duration:g} s)")
    if "magnitude" in own:
        unit, low, high = MAGNITUDE[kind_of, kind]
        if low is None:
            high = ADDITIVE_LIMIT * float(tau_max[joint])
            low = -high
        args["magnitude"] = table.number("magnitude", low=low, high=high)
    if table.has("growth"):
        args["growth"] = table.text("growth", choices=actuator_faults.GROWTHS)
    for name in ("time_constant", "t_end"):
        if table.has(name):
            args[name] = table.number(name)
    if table.has("period"):
        args["period"] = table.number("period", low=dt)
    if table.has("duty"):
        args["duty"] = table.number("duty")
    if table.has("intervals"):
        pairs = table.raw("intervals")
        if not (isinstance(pairs, list) and all(isinstance(p, list) and len(p) == 2 for p in pairs)):
            table.fail("intervals", "must be a list of [start, end] pairs")
        args["intervals"] = tuple(Table({"intervals": p}, where, ("intervals",), ScenarioError).numbers("intervals")
                                  for p in pairs)
    if kind_of == "sensor":
        args["encoder"] = table.text("encoder", choices=sensor_faults.ENCODERS)
    model = table.build(SensorFault if kind_of == "sensor" else ActuatorFault, **args)
    return Fault(table.text("id", default_id), joints[joint], model, cli)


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
    for item in named:
        key, _, value = (s.strip() for s in item.partition("="))
        key = FAULT_SPEC_ALIASES.get(key, key)
        if key in table:
            raise ScenarioError(where, key, "given twice")
        if key in FAULT_SPEC_TEXT:
            table[key] = value
            continue
        try:
            table[key] = float(value)
        except ValueError:
            raise ScenarioError(where, key, f"must be a number, got {value!r}") from None
    return table
