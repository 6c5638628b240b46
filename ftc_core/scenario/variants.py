"""A scenario's variants ([[variants]] or --compare) and claims ([[claims]]).

--compare KEY=V1,V2 gives one axis; several axes give their product, labelled
'KEY=V KEY2=V2' in the order given.  An axis given twice, a value repeated within an axis,
or ftc (which sets adapt_f and sensor_ftc) together with adapt_f or sensor_ftc is an error:
a label always says exactly how its variant runs.
"""
from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from typing import Sequence

from ftc_input import Table, describe

from ..sensor_faults import ENCODERS
from .faults import Fault
from .schema import FLAGS, LOOPS, ScenarioError

LABEL = re.compile(r"^[A-Za-z0-9][A-Za-z0-9 _=+.()-]*$")
VARIANT_KEYS = ("label", "faults", "loop", "friction") + FLAGS
CLAIM_KEYS = ("text", "variant", "joint", "metric", "versus", "min", "max", "equals", "never",
              "baseline", "checks", "known_issue")
COMPARE_KEYS = ("ftc", "faults", "friction", "loop") + FLAGS
_FTC_SETS = ("adapt_f", "sensor_ftc")
_METRIC_KINDS = {"isolated_encoder": "encoder", "active_encoder": "encoder", "unisolated": "boolean"}   # else numbers
_SWITCH = {"on": True, "true": True, "yes": True, "off": False, "false": False, "no": False}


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


def compare_variants(specs: Sequence[str]) -> list[dict]:
    """['ftc=on,off', 'friction=on,off'] -> variant tables for their product, labelled
    'ftc=on friction=off'.  ftc switches adapt_f and sensor_ftc together (off: the nominal
    backstepping law, and the primary encoder always feeds back)."""
    axes, keys = [], []
    for spec in specs:
        key, sep, values = (s.strip() for s in spec.partition("="))
        where = f"--compare {spec!r}"
        if not sep or key not in COMPARE_KEYS:
            raise ScenarioError(where, None, f"expected KEY=VALUE,VALUE with KEY one of {', '.join(COMPARE_KEYS)}")
        if key in keys:
            raise ScenarioError(where, key, "this axis is already given: put all its values in one --compare")
        clash = [k for k in keys if {k, key} & {"ftc"} and {k, key} & set(_FTC_SETS)]
        if clash:
            raise ScenarioError(where, key, f"conflicts with --compare {clash[0]}=...: ftc sets adapt_f and "
                                            "sensor_ftc together")
        keys.append(key)
        options, seen = [], set()
        for value in (v.strip() for v in values.split(",")):
            if key == "loop":
                if value not in LOOPS:
                    raise ScenarioError(where, key, f"must be one of {', '.join(LOOPS)}, got {value!r}")
                label, fields = f"loop={value}", {"loop": value}
            elif value.lower() in _SWITCH:
                on = _SWITCH[value.lower()]
                label = f"{key}={'on' if on else 'off'}"
                fields = dict.fromkeys(_FTC_SETS, on) if key == "ftc" else {key: on}
            else:
                raise ScenarioError(where, key, f"values must be on or off, got {value!r}")
            if label in seen:
                raise ScenarioError(where, key, f"{label.split('=')[1]!r} given twice")
            seen.add(label)
            options.append((label, fields))
        axes.append(options)
    tables = []
    for combo in itertools.product(*axes):
        table = {"label": " ".join(label for label, _ in combo)}
        for _, fields in combo:
            table.update(fields)
        tables.append(table)
    return tables


def read_variant(data, where: str, base: dict, faults: list[Fault], explicit: bool = False) -> Variant:
    """A [[variants]] table (or, explicit, a --compare one) over the base configuration.
    --fault faults join every variant that injects faults; a sensor one only those with
    encoders (loop "tick") -- and in an explicit variant without them it is an error."""
    table = Table(data, where, VARIANT_KEYS, ScenarioError)
    label = table.text("label")
    if not LABEL.match(label):
        table.fail("label", f"letters, digits, spaces and _=+.()- only, got {label!r}")
    loop = table.text("loop", base["loop"], LOOPS)
    selected = table.raw("faults", True)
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
        table.fail("faults", f"must be true, false or a list of fault ids, got {describe(selected)}")
    if selected is not False and selected != []:
        for f in (f for f in faults if f.cli):
            if loop == "tick" or not f.is_sensor:
                chosen.append(f)
            elif explicit:
                table.fail("loop", f"'controller' has no encoders for the sensor fault "
                                   f"'{f.describe()}': use loop=tick")
    friction = table.boolean("friction", base["friction"])
    flags = {k: table.boolean(k, base[k]) for k in FLAGS}
    if not table.has("friction_comp"):       # friction ignored: in the controller's model too
        flags["friction_comp"] = base["friction_comp"] and friction
    if loop == "controller" and any(f.is_sensor for f in chosen):
        table.fail("loop", "'controller' has no encoders to fault: sensor faults need loop = 'tick'")
    return Variant(label, loop, friction, flags, tuple(chosen))


def read_claims(top: Table, joints, labels) -> tuple:
    """[[claims]], checked against the metric names and (unless --compare) the variant labels."""
    from ..metrics import JOINT_METRICS

    out = []
    for k, entry in enumerate(top.tables("claims", [])):
        table = Table(entry, f"{top.where}: claims[{k}]", CLAIM_KEYS, ScenarioError)
        claim = {"text": table.text("text"), "variant": table.text("variant"),
                 "joint": joints[table.choice("joint", joints, "joint")], "metric": table.text("metric")}
        if claim["metric"] not in JOINT_METRICS:
            table.fail("metric", f"unknown metric {claim['metric']!r} (metrics: {', '.join(JOINT_METRICS)})")
        if table.has("versus"):
            claim["versus"] = table.text("versus")
        for key in ("variant", "versus"):
            if key in claim and labels is not None and claim[key] not in labels:
                table.fail(key, f"unknown variant {claim[key]!r} (variants: {', '.join(labels)})")
        _read_test(table, claim)
        if table.has("baseline"):
            claim["baseline"] = table.boolean("baseline")
        if table.has("checks"):
            claim["checks"] = table.text("checks")
        if table.has("known_issue"):
            claim["known_issue"] = table.text("known_issue")
        out.append(claim)
    return tuple(out)


def _read_test(table: Table, claim: dict) -> None:
    """The claim's test, one of: min and/or max, equals, never = true; each of a type its metric
    can have (metrics.py: the encoder names, the unisolated flag, else numbers; a ratio (versus)
    is a number), so that the claim can both hold and fail."""
    tests = [k for k in ("min", "max", "equals", "never") if table.has(k)]
    if not tests:
        table.fail("min", "a claim needs min, max, equals or never")
    first = "min/max" if tests[0] in ("min", "max") else tests[0]
    for key in tests[1:]:
        if first != ("min/max" if key in ("min", "max") else key):
            table.fail(key, f"cannot be combined with {first}: a claim tests min and/or max, equals, or never")
    metric = claim["metric"]
    kind = "number" if "versus" in claim else _METRIC_KINDS.get(metric, "number")
    if "versus" in claim and metric in _METRIC_KINDS:
        table.fail("versus", f"metric {metric!r} is not a number: it has no ratio")
    for key in ("min", "max"):
        if table.has(key):
            if kind != "number":
                table.fail(key, f"metric {metric!r} is not a number (use equals or never)")
            claim[key] = table.number(key)
    if "min" in claim and "max" in claim and claim["min"] > claim["max"]:
        table.fail("max", f"{claim['max']:g} is below min = {claim['min']:g}: the claim can never hold")
    if table.has("equals"):
        value = table.raw("equals")
        if kind == "encoder":
            table.text("equals", choices=ENCODERS)
        elif kind == "boolean":
            table.boolean("equals")
        else:
            table.number("equals")
        claim["equals"] = value
    if table.has("never"):
        if not table.boolean("never"):
            table.fail("never", "must be true, got false (to claim that the metric has a value, give min, "
                                "max or equals)")
        claim["never"] = True
