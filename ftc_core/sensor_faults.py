"""Encoder faults: what a sensor reads instead of the joint angle q.

reading = gain * (q + noise) + offset, then quantised; `stuck` repeats the last reading,
`invalid` reads NaN.  Each fault is active on [t0, t_end).  Each kind is one registered
class below (fault_kinds explains the registry): adding a kind is adding a class.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields as dataclass_fields
from typing import Sequence

import numpy as np

from ftc_input import FieldError

from .fault_kinds import CampaignClass, FaultKind, Field, KindParams, Registry

ENCODERS = ("primary", "backup")
FIELDS = {f.name: f for f in (
    Field("magnitude", "rad", default=0.0, alias="mag", help_unit=True),
    Field("period", "s", default=1.0, low="dt"),
    Field("duty", default=0.1))}
SENSOR = Registry("sensor", FIELDS)


def _magnitude(unit: str, low: float, high: float, shown: str | None = None) -> Field:
    return Field("magnitude", unit, default=0.0, low=low, high=high, alias="mag", shown=shown, help_unit=True)


class SensorKind(FaultKind):
    """A sensor fault kind.  `apply` writes its effect on one encoder column of SensorArrays
    where it is on.  invalid_reading: the reading is NaN or out of range, which the tick's
    range check always catches (campaign metrics: always isolable)."""

    invalid_reading = False
    campaign = CampaignClass()

    def apply(self, fault, t: np.ndarray, on: np.ndarray, out: "SensorArrays", col: int) -> None:
        raise NotImplementedError

    def describe(self, fault, joint: str) -> str:
        return f"sensor {joint} {fault.encoder} {fault.kind}{self.size_text(fault)} at {fault.t0:g} s"


def add(array: np.ndarray, col: int, on: np.ndarray, value) -> None:
    """array[on, col] += value (value a number or one per row), in place on the column: a ufunc with
    `where`, 6x faster than the fancy-indexed form on a 10,000-row run, with the same sums."""
    column = array[:, col]
    np.add(column, value, out=column, where=on)


class Pulsed(SensorKind):
    """On for `duty` of every `period` from t0 (within [t0, t_end))."""

    def active(self, fault, t):
        return self.window(fault, t) & (np.mod(t - fault.t0, fault.period) < fault.duty * fault.period)


@SENSOR.register
class Offset(SensorKind):
    """The reading is off by `magnitude` rad."""
    name = "offset"
    fields = (_magnitude("rad", -2 * math.pi, 2 * math.pi),)
    campaign = CampaignClass(rank=0)

    def apply(self, fault, t, on, out, col):
        add(out.offset, col, on, fault.magnitude)


@SENSOR.register
class Drift(SensorKind):
    """The reading drifts at `magnitude` rad/s from t0."""
    name = "drift"
    fields = (_magnitude("rad/s", -10.0, 10.0),)
    campaign = CampaignClass(rank=1)

    def apply(self, fault, t, on, out, col):
        add(out.offset, col, on, fault.magnitude * (t - fault.t0))


@SENSOR.register
class Spikes(Pulsed):
    """Offsets of `magnitude` rad for `duty` of every `period`."""
    name = "spikes"
    fields = (_magnitude("rad", -2 * math.pi, 2 * math.pi), "period", "duty")
    campaign = CampaignClass(ranges={"period": (0.5, 1.5), "duty": (0.02, 0.1)}, rank=4)

    def apply(self, fault, t, on, out, col):
        add(out.offset, col, on, fault.magnitude)


@SENSOR.register
class Dropouts(Pulsed):
    """No reading (NaN) for `duty` of every `period`."""
    name = "dropouts"
    fields = ("period", "duty")
    invalid_reading = True
    campaign = CampaignClass(ranges={"period": (0.5, 1.5), "duty": (0.02, 0.1)}, rank=5)

    def apply(self, fault, t, on, out, col):
        out.invalid[on, col] = 1


@SENSOR.register
class Stuck(SensorKind):
    """The reading repeats the last one from t0."""
    name = "stuck"
    campaign = CampaignClass(rank=2)

    def apply(self, fault, t, on, out, col):
        out.stuck[on, col] = 1


@SENSOR.register
class Gain(SensorKind):
    """The reading is (1 + `magnitude`) times the angle."""
    name = "gain"
    fields = (_magnitude("relative", -1.0, 10.0, shown=" (relative)"),)
    campaign = CampaignClass(rank=3)

    def apply(self, fault, t, on, out, col):
        column = out.gain[:, col]
        np.multiply(column, 1 + fault.magnitude, out=column, where=on)


@SENSOR.register
class Nan(SensorKind):
    """No reading (NaN) from t0."""
    name = "nan"
    invalid_reading = True
    campaign = CampaignClass(rank=6)

    def apply(self, fault, t, on, out, col):
        out.invalid[on, col] = 1


@SENSOR.register
class OutOfRange(SensorKind):
    """The reading jumps by `magnitude` rad, out of the joint's range."""
    name = "out_of_range"
    fields = (_magnitude("rad", -100.0, 100.0),)
    invalid_reading = True
    campaign = CampaignClass(rank=7)

    def apply(self, fault, t, on, out, col):
        add(out.offset, col, on, fault.magnitude)


@dataclass(frozen=True, repr=False)
class SensorFault(KindParams):
    joint: int
    encoder: str            # "primary" | "backup"
    kind: str               # one of SENSOR.names() (KINDS)
    t0: float               # s
    magnitude: float = 0.0  # offset/spikes/out_of_range: rad; drift: rad/s; gain: relative error
    period: float = 1.0     # spikes/dropouts: s
    duty: float = 0.1       # spikes/dropouts: on fraction of each period
    t_end: float = math.inf
    params: tuple = ()      # a kind's own fields, (name, value) pairs (fault_kinds.build)

    def __post_init__(self):
        if self.kind not in SENSOR:
            raise FieldError("kind", f"must be one of {SENSOR.names()}, got {self.kind!r}", "sensor fault")
        if self.encoder not in ENCODERS:
            raise FieldError("encoder", f"must be one of {ENCODERS}, got {self.encoder!r}", "sensor fault")
        if isinstance(self.joint, bool) or not isinstance(self.joint, (int, np.integer)) or self.joint < 0:
            raise FieldError("joint", f"must be a non-negative integer, got {self.joint!r}", "sensor fault")
        if not (math.isfinite(self.t0) and self.t0 >= 0):
            raise FieldError("t0", f"must be finite and >= 0, got {self.t0!r}", "sensor fault")
        if not math.isfinite(self.magnitude):
            raise FieldError("magnitude", f"must be finite, got {self.magnitude!r}", "sensor fault")
        self.kind_class.check(self, lambda f, req, v: FieldError(f, f"{req}, got {v!r}", "sensor fault"))
        if not (self.period > 0 and math.isfinite(self.period)):
            raise FieldError("period", f"must be > 0, got {self.period!r}", "sensor fault")
        if not 0 < self.duty <= 1:
            raise FieldError("duty", f"must be in (0, 1], got {self.duty!r}", "sensor fault")
        if not self.t_end > self.t0:
            raise FieldError("t_end", f"must be > t0 ({self.t0}), got {self.t_end!r}", "sensor fault")

    registry = SENSOR

    @property
    def kind_class(self) -> SensorKind:
        return SENSOR[self.kind]

    def active(self, t: np.ndarray) -> np.ndarray:
        return self.kind_class.active(self, t)


@dataclass
class SensorArrays:
    """Per tick and encoder column ([primary 0..n-1, backup 0..n-1]): the sensor model's inputs."""

    gain: np.ndarray = field(metadata={"healthy": 1.0})
    offset: np.ndarray = field(metadata={"healthy": 0.0})
    stuck: np.ndarray = field(metadata={"healthy": 0.0})
    invalid: np.ndarray = field(metadata={"healthy": 0.0})


_HEALTHY = {f.name: f.metadata["healthy"] for f in dataclass_fields(SensorArrays)}   # each field without a fault
_SHARED: dict = {}          # (field, shape) -> its healthy array, read-only, shared


def _healthy(name: str, shape: tuple) -> np.ndarray:
    """The healthy array of a field no fault writes: made once per shape and shared read-only,
    so a run does not fill (and page in) four fresh arrays per call."""
    key = (name, shape)
    if key not in _SHARED:
        if len(_SHARED) >= 16:
            _SHARED.clear()
        array = np.full(shape, _HEALTHY[name])
        array.setflags(write=False)
        _SHARED[key] = array
    return _SHARED[key]


class _Written:
    """What a kind's apply() writes into: each field is made, healthy, when first used (in the
    scratch array of that field and shape, reset, when a scratch dict is given)."""

    def __init__(self, shape: tuple, scratch: dict | None = None):
        self.shape, self.made, self.scratch = shape, {}, scratch

    def __getattr__(self, name: str) -> np.ndarray:
        if name not in _HEALTHY:
            raise AttributeError(name)
        if name not in self.made:
            healthy, key = _HEALTHY[name], (name, self.shape)
            if self.scratch is None or key not in self.scratch:
                array = np.zeros(self.shape) if healthy == 0.0 else np.full(self.shape, healthy)
                if self.scratch is not None:
                    if len(self.scratch) >= 8:
                        self.scratch.clear()
                    self.scratch[key] = array
            else:
                array = self.scratch[key]
                array.fill(healthy)
            self.made[name] = array
        return self.made[name]


def sensor_arrays(faults: Sequence[SensorFault], t: np.ndarray, n: int, scratch: dict | None = None) -> SensorArrays:
    """The sensor model's inputs at times t for n joints; the fields no fault writes are shared
    read-only arrays.  With `scratch` (a dict the caller keeps), the fields a fault writes are made
    in its arrays, reused from call to call (no fresh pages to fault in): the result is then valid
    only until the next call with the same scratch."""
    shape = (t.size, 2 * n)
    out = _Written(shape, scratch)
    for f in faults:
        if f.joint >= n:
            raise ValueError(f"sensor fault joint {f.joint}: robot has {n} joints")
        col = f.joint + (n if f.encoder == "backup" else 0)
        f.kind_class.apply(f, t, f.active(t), out, col)
    return SensorArrays(**{name: out.made[name] if name in out.made else _healthy(name, shape)
                           for name in _HEALTHY})


def __getattr__(name):
    if name == "KINDS":              # the registered kinds, in order (read when asked)
        return SENSOR.names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
