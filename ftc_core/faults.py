"""Actuator fault time profiles (Ali, Mehmood, Iqbal 2021, Eqs 6-7).

A fault is Upsilon(t - T_f) * Phi(t): a step at the fault time T_f times a time
profile Phi. Additive kinds (abrupt, incipient, intermittent) add a torque in N m;
loss of effectiveness ("loe") scales the applied torque to (1 - rho(t)) * tau.
Each kind is one registered class below (fault_kinds explains the registry): adding a
kind is adding a class.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ftc_input import FieldError

from .fault_kinds import CampaignClass, FaultKind, Field, KindParams, Registry

GROWTHS = ("exponential", "ramp")
# Each rho_i < 1, so the combined rho is < 1 mathematically; clipping keeps it so after rounding.
RHO_MAX = float(np.nextafter(1.0, 0.0))
ADDITIVE_LIMIT = 10.0            # scenario files: |additive actuator fault| <= 10 tau_max of its joint

# the fields kinds share (their order: the order the scenario loader reads them in)
FIELDS = {f.name: f for f in (
    Field("magnitude", "N m", low=-ADDITIVE_LIMIT, high=ADDITIVE_LIMIT, scale="tau_max", alias="mag",
          help_unit=True),
    Field("growth", default="exponential", kind="text", choices=GROWTHS),
    Field("time_constant", "s", default=1.0, alias="tau"),
    Field("period", "s", default=1.0, low="dt"),
    Field("duty", default=0.5),
    Field("intervals", "s", default=(), kind="intervals"))}
ACTUATOR = Registry("actuator", FIELDS)


class ActuatorKind(FaultKind):
    """An actuator fault kind.  scales_torque: its profile is a loss of effectiveness rho
    (combined multiplicatively), else an additive torque (N m, summed)."""

    scales_torque = False
    campaign = CampaignClass(unit="tau_max", high=1.0, signed=True)

    def profile(self, fault, t: np.ndarray, elapsed: np.ndarray):
        """Phi at t (elapsed = max(t - t0, 0)); multiplied by the magnitude on [t0, t_end)."""
        return 1.0

    def describe(self, fault, joint: str) -> str:
        return f"actuator {joint} {fault.kind}{self.size_text(fault)} at {fault.t0:g} s"


@ACTUATOR.register
class Abrupt(ActuatorKind):
    """A step of `magnitude` N m at t0."""
    name = "abrupt"
    fields = ("magnitude",)
    campaign = CampaignClass(unit="tau_max", high=1.0, signed=True, rank=0)


@ACTUATOR.register
class Incipient(ActuatorKind):
    """A torque growing to `magnitude` with `time_constant`: 1 - exp(-t/T), or a ramp over T."""
    name = "incipient"
    fields = ("magnitude", "growth", "time_constant")
    campaign = CampaignClass(unit="tau_max", high=1.0, signed=True, ranges={"time_constant": (0.2, 2.0)}, rank=1)

    def profile(self, fault, t, elapsed):
        if fault.growth == "exponential":
            return -np.expm1(-elapsed / fault.time_constant)
        return np.minimum(elapsed / fault.time_constant, 1.0)


@ACTUATOR.register
class Intermittent(ActuatorKind):
    """`magnitude` on for `duty` of every `period` from t0, or on the explicit `intervals`."""
    name = "intermittent"
    fields = ("magnitude", "period", "duty", "intervals")
    campaign = CampaignClass(unit="tau_max", high=1.0, signed=True,
                             ranges={"period": (0.5, 2.0), "duty": (0.2, 0.8)}, rank=2)

    def profile(self, fault, t, elapsed):
        if fault.intervals:
            bounds = np.array(fault.intervals)
            tt = t[..., None]
            return ((tt >= bounds[:, 0]) & (tt < bounds[:, 1])).any(axis=-1)
        return np.mod(elapsed, fault.period) < fault.duty * fault.period

    def active(self, fault, t):
        return fault.profile(t) != 0


@ACTUATOR.register
class Loe(ActuatorKind):
    """Loss of effectiveness: the applied torque is (1 - rho) tau from t0, rho = `magnitude`."""
    name = "loe"
    fields = (Field("magnitude", "rho, [0, 1)", low=0.0, high=1.0, alias="mag", shown="", help_unit=True),)
    scales_torque = True
    campaign = CampaignClass(unit="rho", high=0.95, signed=False, rank=3)

    def check(self, fault, bad):
        if not 0 <= fault.magnitude < 1:
            raise bad("magnitude", "loss of effectiveness rho must be in [0, 1)", fault.magnitude)


def _bad(field: str, requirement: str, value) -> FieldError:
    return FieldError(field, f"{requirement}, got {value!r}", "fault")


@dataclass(frozen=True, repr=False)
class ActuatorFault(KindParams):
    """One actuator fault on one joint; `profile(t)` gives its value (N m, or rho for "loe")."""

    joint: int                   # index into the robot's joints
    kind: str                    # one of ACTUATOR.names() (KINDS)
    t0: float                    # fault time T_f, s (>= 0)
    magnitude: float             # N m for additive kinds; rho in [0, 1) for "loe"
    growth: str = "exponential"  # incipient: "exponential" or "ramp"
    time_constant: float = 1.0   # s, incipient growth time (> 0)
    period: float = 1.0          # s, intermittent on/off period (> 0)
    duty: float = 0.5            # intermittent: on fraction of each period, in (0, 1]
    intervals: tuple[tuple[float, float], ...] = ()  # intermittent: explicit [start, end) on-intervals, s
    t_end: float = math.inf      # s, the fault disappears at t_end (> t0)
    params: tuple = ()           # a kind's own fields, (name, value) pairs (fault_kinds.build)

    def __post_init__(self):
        if isinstance(self.joint, bool) or not isinstance(self.joint, (int, np.integer)) or self.joint < 0:
            raise _bad("joint", "must be a non-negative integer", self.joint)
        if self.kind not in ACTUATOR:
            raise _bad("kind", f"must be one of {ACTUATOR.names()}", self.kind)
        if not (math.isfinite(self.t0) and self.t0 >= 0):
            raise _bad("t0", "must be finite and >= 0", self.t0)
        if not math.isfinite(self.magnitude):
            raise _bad("magnitude", "must be finite", self.magnitude)
        self.kind_class.check(self, _bad)
        if self.growth not in GROWTHS:
            raise _bad("growth", f"must be one of {GROWTHS}", self.growth)
        if not (math.isfinite(self.time_constant) and self.time_constant > 0):
            raise _bad("time_constant", "must be finite and > 0", self.time_constant)
        if not (math.isfinite(self.period) and self.period > 0):
            raise _bad("period", "must be finite and > 0", self.period)
        if not 0 < self.duty <= 1:
            raise _bad("duty", "must be in (0, 1]", self.duty)
        self._check_intervals()
        if not self.t_end > self.t0:  # also rejects NaN
            raise _bad("t_end", f"must be > t0 = {self.t0}", self.t_end)

    registry = ACTUATOR

    @property
    def kind_class(self) -> ActuatorKind:
        return ACTUATOR[self.kind]

    def _check_intervals(self):
        """Intervals: only kinds with that field, each start < end, sorted, non-overlapping,
        start >= 0, t0 = first start."""
        if not self.intervals:
            return
        object.__setattr__(self, "intervals", tuple((float(s), float(e)) for s, e in self.intervals))
        if "intervals" not in self.kind_class.field_names():
            users = " or ".join(repr(k.name) for k in ACTUATOR if "intervals" in k.field_names())
            raise _bad("intervals", f"only allowed for kind {users}", self.intervals)
        flat = np.array(self.intervals).ravel()  # s0, e0, s1, e1, ... must be strictly increasing
        if not (np.all(np.isfinite(flat)) and flat[0] >= 0 and np.all(np.diff(flat) > 0)):
            raise _bad("intervals", "must be finite (start, end) pairs with 0 <= start < end, "
                                    "sorted and non-overlapping", self.intervals)
        if self.t0 != flat[0]:
            raise _bad("t0", f"must equal the earliest interval start {flat[0]}", self.t0)

    def profile(self, t: np.ndarray) -> np.ndarray:
        """The fault's value at times t (N m, or rho for "loe"); 0 before t0 and from t_end on."""
        t = np.asarray(t, dtype=float)
        active = (t >= self.t0) & (t < self.t_end)
        elapsed = np.maximum(t - self.t0, 0.0)
        shape = self.kind_class.profile(self, t, elapsed)
        return np.where(active, self.magnitude * shape, 0.0)


def fault_arrays(faults: Sequence[ActuatorFault], t: np.ndarray,
                 n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """(additive torque (N, n), loss of effectiveness rho (N, n)) at times t.

    Several faults on any joints add up; loss of effectiveness combines
    multiplicatively, rho = 1 - prod(1 - rho_i), clipped strictly below 1.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise ValueError(f"t must be 1-D, got shape {t.shape}")
    additive = np.zeros((t.size, n_joints))
    rho = np.zeros((t.size, n_joints))
    effectiveness = {}                         # per joint with a loss of effectiveness
    for fault in faults:
        if not 0 <= fault.joint < n_joints:
            raise ValueError(f"fault joint {fault.joint}: robot has {n_joints} joints")
        if fault.kind_class.scales_torque:
            effectiveness[fault.joint] = effectiveness.get(fault.joint, 1.0) * (1.0 - fault.profile(t))
        else:
            additive[:, fault.joint] += fault.profile(t)
    for joint, kept in effectiveness.items():
        rho[:, joint] = np.minimum(1.0 - kept, RHO_MAX)
    return additive, rho


def first_fault_time(faults: Sequence[ActuatorFault]) -> float:
    """Earliest fault time T_f, math.inf if there are no faults."""
    return min((f.t0 for f in faults), default=math.inf)


def __getattr__(name):
    if name == "KINDS":              # the registered kinds, in order (read when asked: a kind
        return ACTUATOR.names()      # registered later is in it)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
