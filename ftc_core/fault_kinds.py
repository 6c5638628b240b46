"""Fault kinds as registered classes: the one place a kind of fault is declared.

Every kind (actuator: ftc_core/faults.py, sensor: ftc_core/sensor_faults.py) is one subclass
of ActuatorKind or SensorKind, registered with `@ACTUATOR.register` or `@SENSOR.register`.
The class declares everything the rest of the toolchain asks of a kind:

    name       the word the scenario files, --fault, the panel and campaign classes use
    fields     the fields that apply to it beyond the common ones (joint, kind, t0, t_end and,
               for sensor faults, encoder): names of the shared Field objects of its fault type
               (faults.FIELDS, sensor_faults.FIELDS) or Field objects of its own; a field of
               its own is kept in the fault's `params` and read as an attribute (fault.rate)
    check      its own validation of a fault's values (beyond the fields' shared checks)
    profile / apply   its time profile: what fault_arrays / sensor_arrays compute
    active     where it is on; edges: where that switches (marked in plots, the metrics'
               recovery windows)
    describe   the one-line text of a fault of this kind
    campaign   a CampaignClass: how campaign SPECs draw it (None: not offered to campaigns)

The scenario loader (scenario/faults.py), the campaign (campaign/spec.py, draw.py), the panel
and the plots read the registries; none of them names a kind.  Adding a kind is adding one
class (tests/test_fault_registry.py defines one in the test alone).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields as dataclass_fields
from typing import Any, Callable

import numpy as np

REQUIRED = object()


@dataclass(frozen=True)
class Field:
    """One field of a fault table: its unit, the model's default and the scenario's bounds.

    low / high are the scenario loader's bounds (None: none); with scale="tau_max" they are
    in units of the joint's tau_max; low="dt": at least the servo period.  kind: "number",
    "text" (one of `choices`) or "intervals" (a list of [start, end] pairs)."""

    name: str
    unit: str = ""
    default: Any = REQUIRED
    low: Any = None
    high: float | None = None
    scale: str | None = None
    kind: str = "number"
    choices: tuple = ()
    alias: str | None = None     # --fault's short name (t0: t, magnitude: mag, ...)
    shown: str | None = None     # describe()'s unit text after the value (default " " + unit)
    help_unit: bool = False      # --help shows [unit]

    def bounds(self, tau_max: float, dt: float) -> tuple:
        scale = tau_max if self.scale == "tau_max" else 1.0
        low = dt if self.low == "dt" else None if self.low is None else self.low * scale
        return low, None if self.high is None else self.high * scale

    def help(self) -> str:
        return self.name + (f" ({self.alias})" if self.alias else "") + (f" [{self.unit}]" if self.help_unit else "")


@dataclass(frozen=True)
class CampaignClass:
    """How a campaign SPEC draws a kind: its magnitude's unit there ("tau_max": drawn as a
    fraction of the joint's tau_max), the magnitude range's upper bound, whether the SPEC's
    `signed` (a random sign) defaults to true and is allowed, the extra ranges (drawn uniformly)
    with their defaults, and `rank`, the place of the class among the campaign's classes
    (the order in which draws pick them; shipped kinds keep the order seeds were drawn in)."""

    unit: str | None = None         # None: the magnitude field's unit
    high: float | None = None
    signed: bool | None = None      # None: signed if the kind has a magnitude
    ranges: dict = field(default_factory=dict)
    rank: float = math.inf


class FaultKind:
    """The base of every kind: see the module docstring."""

    type: str = ""                      # "actuator" | "sensor"
    name: str = ""
    fields: tuple = ()                  # shared field names or own Field objects
    campaign: CampaignClass | None = None
    shared: dict = {}                   # set by the registry: the fault type's shared Fields

    def field_objects(self) -> tuple[Field, ...]:
        return tuple(self.shared[f] if isinstance(f, str) else f for f in self.fields)

    def field_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.field_objects())

    def own_fields(self) -> tuple[Field, ...]:
        """Fields the fault dataclass does not have: kept in its params.  (A Field named like a
        shared one, e.g. a magnitude with the kind's own unit and bounds, is not one of them.)"""
        return tuple(f for f in self.fields if not isinstance(f, str) and f.name not in self.shared)

    def magnitude_field(self) -> Field | None:
        return next((f for f in self.field_objects() if f.name == "magnitude"), None)

    def check(self, fault, bad: Callable) -> None:
        """Raise bad(field, requirement, value) on a value this kind rejects (after the shared checks
        of joint, kind, t0 and a finite magnitude).  Here: its own fields given and finite."""
        own = {f.name: f for f in self.own_fields()}
        for key, _ in fault.params:
            if key not in own:
                raise bad("params", f"{key!r} is not a field of kind {self.name!r}", fault.params)
        for f in own.values():
            value = getattr(fault, f.name, REQUIRED)
            if value is REQUIRED:
                raise bad(f.name, "must be given", None)
            if f.kind == "number" and not math.isfinite(value):
                raise bad(f.name, "must be finite", value)

    def window(self, fault, t: np.ndarray) -> np.ndarray:
        return (t >= fault.t0) & (t < fault.t_end)

    def active(self, fault, t: np.ndarray) -> np.ndarray:
        """Where (on t) the fault is on: its edges are where this switches."""
        return self.window(fault, t)

    def edges(self, fault, t: np.ndarray) -> list[tuple[float, bool]]:
        """(instant, on?) of every switch of `active` on the grid t (t[0] if on from the start):
        the instants plots mark and the recovery metrics start from."""
        on = self.active(fault, t).astype(int)
        return [(float(t[k]), bool(on[k])) for k in np.flatnonzero(np.diff(np.concatenate([[0], on])) != 0)]

    def size_text(self, fault) -> str:
        m = self.magnitude_field()
        if m is None:
            return ""
        return f" {fault.magnitude:g}" + (f" {m.unit}" if m.shown is None else m.shown)


class Registry:
    """The kinds of one fault type, in registration order."""

    def __init__(self, type_: str, shared: dict[str, Field]):
        self.type = type_
        self.shared = shared
        self._kinds: dict[str, FaultKind] = {}

    def register(self, cls):
        """Class decorator: register an instance of the kind class (its name must be new)."""
        if not cls.name or cls.name in self._kinds:
            raise ValueError(f"{self.type} fault kind {cls.name!r}: no name, or registered twice")
        kind = cls()
        kind.type, kind.shared = self.type, self.shared
        for f in kind.fields:
            if isinstance(f, str) and f not in self.shared:
                raise ValueError(f"{self.type} fault kind {cls.name!r}: unknown shared field {f!r}")
        self._kinds[cls.name] = kind
        return cls

    def unregister(self, name: str) -> None:
        del self._kinds[name]

    def names(self) -> tuple[str, ...]:
        return tuple(self._kinds)

    def __getitem__(self, name: str) -> FaultKind:
        return self._kinds[name]

    def __contains__(self, name) -> bool:
        return name in self._kinds

    def __iter__(self):
        return iter(self._kinds.values())

    def all_fields(self) -> tuple[str, ...]:
        """Every kind field name, shared ones in their declared order first."""
        names = dict.fromkeys(n for n in self.shared if any(n in k.field_names() for k in self))
        names.update(dict.fromkeys(f.name for k in self for f in k.own_fields()))
        return tuple(names)

    def field(self, name: str) -> Field:
        if name in self.shared:
            return self.shared[name]
        return next(f for k in self for f in k.own_fields() if f.name == name)


class KindParams:
    """Mixin of the fault dataclasses: a kind's own fields live in `params` ((name, value) pairs)."""

    def __getattr__(self, name):
        """A kind's own field: its value in params, else the field's default."""
        if not name.startswith("_") and "kind" in self.__dict__:
            for key, value in self.__dict__.get("params", ()):
                if key == name:
                    return value
            kind = self.registry._kinds.get(self.__dict__["kind"])
            field = next((f for f in kind.own_fields() if f.name == name), None) if kind else None
            if field is not None and field.default is not REQUIRED:
                return field.default
        raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")

    def __repr__(self):      # the dataclass's, params left out when empty (as before the registry)
        shown = [f for f in dataclass_fields(self) if f.name != "params" or self.params]
        return f"{type(self).__name__}({', '.join(f'{f.name}={getattr(self, f.name)!r}' for f in shown)})"


def build(cls, registry: Registry, **kwargs):
    """cls(**kwargs) (ActuatorFault or SensorFault), the kind's own fields given moved into params
    (those not given read as their defaults)."""
    kind = registry._kinds.get(kwargs.get("kind"))
    own = [f.name for f in kind.own_fields()] if kind else []
    params = tuple((name, kwargs.pop(name)) for name in own if name in kwargs)
    return cls(**kwargs, params=params) if params else cls(**kwargs)
