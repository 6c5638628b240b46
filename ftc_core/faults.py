"""Actuator fault time profiles (Ali, Mehmood, Iqbal 2021, Eqs 6-7).

A fault is Upsilon(t - T_f) * Phi(t): a step at the fault time T_f times a time
profile Phi. Additive kinds (abrupt, incipient, intermittent) add a torque in N m;
loss of effectiveness ("loe") scales the applied torque to (1 - rho(t)) * tau.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ftc_input import FieldError

KINDS = ("abrupt", "incipient", "intermittent", "loe")
GROWTHS = ("exponential", "ramp")
# Each rho_i < 1, so the combined rho is < 1 mathematically; clipping keeps it so after rounding.
RHO_MAX = float(np.nextafter(1.0, 0.0))


def _bad(field: str, requirement: str, value) -> FieldError:
    return FieldError(field, f"{requirement}, got {value!r}", "fault")


@dataclass(frozen=True)
class ActuatorFault:
    """One actuator fault on one joint; `profile(t)` gives its value (N m, or rho for "loe")."""

    joint: int                   # index into the robot's joints
    kind: str                    # "abrupt" | "incipient" | "intermittent" | "loe"
    t0: float                    # fault time T_f, s (>= 0)
    magnitude: float             # N m for additive kinds; rho in [0, 1) for "loe"
    growth: str = "exponential"  # incipient: "exponential" or "ramp"
    time_constant: float = 1.0   # s, incipient growth time (> 0)
    period: float = 1.0          # s, intermittent on/off period (> 0)
    duty: float = 0.5            # intermittent: on fraction of each period, in (0, 1]
    intervals: tuple[tuple[float, float], ...] = ()  # intermittent: explicit [start, end) on-intervals, s
    t_end: float = math.inf      # s, the fault disappears at t_end (> t0)

    def __post_init__(self):
        if isinstance(self.joint, bool) or not isinstance(self.joint, (int, np.integer)) or self.joint < 0:
            raise _bad("joint", "must be a non-negative integer", self.joint)
        if self.kind not in KINDS:
            raise _bad("kind", f"must be one of {KINDS}", self.kind)
        if not (math.isfinite(self.t0) and self.t0 >= 0):
            raise _bad("t0", "must be finite and >= 0", self.t0)
        if not math.isfinite(self.magnitude):
            raise _bad("magnitude", "must be finite", self.magnitude)
        if self.kind == "loe" and not 0 <= self.magnitude < 1:
            raise _bad("magnitude", "loss of effectiveness rho must be in [0, 1)", self.magnitude)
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

    def _check_intervals(self):
        """Intervals: intermittent only, each start < end, sorted, non-overlapping, start >= 0, t0 = first start."""
        if not self.intervals:
            return
        object.__setattr__(self, "intervals", tuple((float(s), float(e)) for s, e in self.intervals))
        if self.kind != "intermittent":
            raise _bad("intervals", "only allowed for kind 'intermittent'", self.intervals)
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
        if self.kind == "incipient":
            if self.growth == "exponential":
                shape = -np.expm1(-elapsed / self.time_constant)
            else:
                shape = np.minimum(elapsed / self.time_constant, 1.0)
        elif self.kind == "intermittent":
            if self.intervals:
                bounds = np.array(self.intervals)
                tt = t[..., None]
                shape = ((tt >= bounds[:, 0]) & (tt < bounds[:, 1])).any(axis=-1)
            else:
                shape = np.mod(elapsed, self.period) < self.duty * self.period
        else:  # abrupt, loe: a plain step
            shape = 1.0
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
        if fault.kind == "loe":
            effectiveness[fault.joint] = effectiveness.get(fault.joint, 1.0) * (1.0 - fault.profile(t))
        else:
            additive[:, fault.joint] += fault.profile(t)
    for joint, kept in effectiveness.items():
        rho[:, joint] = np.minimum(1.0 - kept, RHO_MAX)
    return additive, rho


def first_fault_time(faults: Sequence[ActuatorFault]) -> float:
    """Earliest fault time T_f, math.inf if there are no faults."""
    return min((f.t0 for f in faults), default=math.inf)
