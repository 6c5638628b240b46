"""Reference trajectories q_d(t), qd_d(t), qdd_d(t) per joint, all analytic.

Derivatives are closed-form (no numerical differentiation), so a controller's
feed-forward terms are exact. Every class has `evaluate(t) -> (q, qd, qdd)`, and
`speed_peaks()`: the instants of its largest speed (a minimum-jerk segment of distance d over T
peaks at its middle, 1.875 d / T), which a check sampled at the ticks could miss.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from ftc_input import FieldError


def _require(cls: str, field: str, ok: bool, requirement: str, value) -> None:
    if not ok:
        raise FieldError(field, f"{requirement}, got {value!r}", cls)


def _finite(obj, *fields: str) -> None:
    for field in fields:
        value = getattr(obj, field)
        _require(type(obj).__name__, field, math.isfinite(value), "must be finite", value)


def blend(u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic (minimum-jerk) blend s(u) = 10u^3 - 15u^4 + 6u^5 and its first two
    derivatives in u; u is clipped to [0, 1], where s' = s'' = 0 at both ends.  Products only
    (u * u * u, not u**3: pow differs between libms, and from the C loops' copy of this blend)."""
    u = np.clip(u, 0.0, 1.0)
    s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    ds = 30.0 * u**2 * (1.0 - u) ** 2
    dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u)
    return s, ds, dds


def _quintic(t, t0, duration, start, end):
    """Rest-to-rest move start -> end over [t0, t0 + duration]; holds outside. The
    (1 - s) start + s end form hits both end points exactly."""
    s, ds, dds = blend((t - t0) / duration)
    delta = end - start
    return (1.0 - s) * start + s * end, delta * ds / duration, delta * dds / duration**2


@dataclass(frozen=True)
class Hold:
    """Constant position."""

    value: float

    def __post_init__(self):
        _finite(self, "value")

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        return np.full_like(t, self.value), np.zeros_like(t), np.zeros_like(t)

    def speed_peaks(self) -> tuple[float, ...]:
        """The instants of its largest speed (none: it never moves)."""
        return ()


@dataclass(frozen=True)
class SmoothMove:
    """Minimum-jerk move from start to target over [t0, t0 + duration], zero velocity and
    acceleration at both ends; holds start before and target after."""

    start: float
    target: float
    t0: float
    duration: float

    def __post_init__(self):
        _finite(self, "start", "target", "t0", "duration")
        _require("SmoothMove", "duration", self.duration > 0, "must be > 0", self.duration)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        return _quintic(t, self.t0, self.duration, self.start, self.target)

    def speed_peaks(self) -> tuple[float, ...]:
        """The instant of its largest speed: the middle, 1.875 |target - start| / duration."""
        return (self.t0 + self.duration / 2,)


@dataclass(frozen=True)
class Sinusoid:
    """offset + amplitude * sin(2 pi f t + phase); with ramp > 0 the amplitude is faded in by
    the quintic blend over [0, ramp] so the reference starts at rest (no step in qd or qdd)."""

    offset: float
    amplitude: float
    frequency: float  # Hz
    phase: float = 0.0
    ramp: float = 0.0  # s

    def __post_init__(self):
        _finite(self, "offset", "amplitude", "frequency", "phase", "ramp")
        _require("Sinusoid", "frequency", self.frequency >= 0, "must be >= 0", self.frequency)
        _require("Sinusoid", "ramp", self.ramp >= 0, "must be >= 0", self.ramp)

    @property
    def omega(self) -> float:
        """The angular frequency 2 pi f, rad/s."""
        return 2.0 * math.pi * self.frequency

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        w = self.omega
        angle = w * t + self.phase
        sin, cos = np.sin(angle), np.cos(angle)
        a = self.amplitude
        if not self.ramp > 0:
            return self._faded(sin, cos, w, 1.0, 0.0, 0.0)
        flat = t.ravel()
        fading = int(np.searchsorted(flat, self.ramp)) if flat.size and np.all(flat[1:] >= flat[:-1]) else None
        if fading is None:                     # unsorted times: the blend everywhere
            b, db, ddb = blend(t / self.ramp)
            return self._faded(sin, cos, w, b, db / self.ramp, ddb / self.ramp**2)
        # sorted times: the blend only where it is not yet 1 (from t = ramp on it is exactly
        # s = 1, s' = s'' = 0, and the full formulas reduce to these, to the bit)
        sin, cos = sin.ravel(), cos.ravel()
        q, qd, qdd = np.empty_like(flat), np.empty_like(flat), np.empty_like(flat)
        b, db, ddb = blend(flat[:fading] / self.ramp)
        q[:fading], qd[:fading], qdd[:fading] = self._faded(sin[:fading], cos[:fading], w, b, db / self.ramp,
                                                            ddb / self.ramp**2)
        q[fading:] = self.offset + a * sin[fading:]
        qd[fading:] = a * (w * cos[fading:])
        qdd[fading:] = a * -(w**2 * sin[fading:])
        return q.reshape(t.shape), qd.reshape(t.shape), qdd.reshape(t.shape)

    def speed_peaks(self) -> tuple[float, ...]:
        """The first instant from the end of the ramp on at which its speed peaks, |amplitude| omega
        (cos = +-1; none for frequency 0).  Within the ramp the speed is only sampled."""
        w = self.omega
        if not w > 0:
            return ()
        k = math.ceil((w * self.ramp + self.phase) / math.pi)
        return ((k * math.pi - self.phase) / w,)

    def _faded(self, sin, cos, w, b, db, ddb):
        """q, qd, qdd with the amplitude scaled by the blend b (db, ddb: its time derivatives)."""
        a = self.amplitude
        q = self.offset + a * b * sin
        qd = a * (db * sin + b * w * cos)  # product rule: (b sin)' = b' sin + b w cos
        qdd = a * (ddb * sin + 2.0 * db * w * cos - b * w**2 * sin)
        return q, qd, qdd


@dataclass(frozen=True)
class Waypoints:
    """Consecutive minimum-jerk segments through (times[i], positions[i]), at rest at each
    waypoint: C2, no overshoot; holds the first/last position outside the time range."""

    times: tuple[float, ...]
    positions: tuple[float, ...]

    def __post_init__(self):
        object.__setattr__(self, "times", tuple(float(x) for x in self.times))
        object.__setattr__(self, "positions", tuple(float(x) for x in self.positions))
        times = np.array(self.times)
        _require("Waypoints", "times", times.size >= 2, "need at least 2 points", self.times)
        _require("Waypoints", "times", bool(np.all(np.isfinite(times))), "must be finite", self.times)
        _require("Waypoints", "times", bool(np.all(np.diff(times) > 0)),
                 "must be strictly increasing", self.times)
        _require("Waypoints", "positions", len(self.positions) == times.size,
                 f"must have {times.size} entries like times", self.positions)
        _require("Waypoints", "positions", bool(np.all(np.isfinite(self.positions))),
                 "must be finite", self.positions)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        times, positions = np.array(self.times), np.array(self.positions)
        k = np.clip(np.searchsorted(times, t, side="right") - 1, 0, times.size - 2)
        return _quintic(t, times[k], times[k + 1] - times[k], positions[k], positions[k + 1])

    def speed_peaks(self) -> tuple[float, ...]:
        """The instants of each segment's largest speed: its middle, 1.875 |step| / its duration."""
        return tuple((a + b) / 2 for a, b in zip(self.times, self.times[1:]))


JointReference = Union[Hold, SmoothMove, Sinusoid, Waypoints]


def reference(joints: Sequence[JointReference], t: np.ndarray) -> np.ndarray:
    """(N, 3n) array [q_d, qd_d, qdd_d] for n joints at times t (column blocks: first n
    positions, then n velocities, then n accelerations)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1:
        raise ValueError(f"t must be 1-D, got shape {t.shape}")
    if not joints:
        raise ValueError("reference: need at least one joint")
    n = len(joints)
    out = np.empty((t.size, 3 * n))
    for j, joint in enumerate(joints):
        out[:, j], out[:, n + j], out[:, 2 * n + j] = joint.evaluate(t)
    return out
