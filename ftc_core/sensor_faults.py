"""Encoder faults: what a sensor reads instead of the joint angle q.

reading = gain * (q + noise) + offset, then quantised; `stuck` repeats the last reading,
`invalid` reads NaN.  Each fault is active on [t0, t_end).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ftc_input import FieldError

KINDS = ("offset", "drift", "spikes", "dropouts", "stuck", "gain", "nan", "out_of_range")
ENCODERS = ("primary", "backup")


@dataclass(frozen=True)
class SensorFault:
    joint: int
    encoder: str            # "primary" | "backup"
    kind: str               # see KINDS
    t0: float               # s
    magnitude: float = 0.0  # offset/spikes/out_of_range: rad; drift: rad/s; gain: relative error
    period: float = 1.0     # spikes/dropouts: s
    duty: float = 0.1       # spikes/dropouts: on fraction of each period
    t_end: float = math.inf

    def __post_init__(self):
        if self.kind not in KINDS:
            raise FieldError("kind", f"must be one of {KINDS}, got {self.kind!r}", "sensor fault")
        if self.encoder not in ENCODERS:
            raise FieldError("encoder", f"must be one of {ENCODERS}, got {self.encoder!r}", "sensor fault")
        if isinstance(self.joint, bool) or not isinstance(self.joint, (int, np.integer)) or self.joint < 0:
            raise FieldError("joint", f"must be a non-negative integer, got {self.joint!r}", "sensor fault")
        if not (math.isfinite(self.t0) and self.t0 >= 0):
            raise FieldError("t0", f"must be finite and >= 0, got {self.t0!r}", "sensor fault")
        if not math.isfinite(self.magnitude):
            raise FieldError("magnitude", f"must be finite, got {self.magnitude!r}", "sensor fault")
        if not (self.period > 0 and math.isfinite(self.period)):
            raise FieldError("period", f"must be > 0, got {self.period!r}", "sensor fault")
        if not 0 < self.duty <= 1:
            raise FieldError("duty", f"must be in (0, 1], got {self.duty!r}", "sensor fault")
        if not self.t_end > self.t0:
            raise FieldError("t_end", f"must be > t0 ({self.t0}), got {self.t_end!r}", "sensor fault")

    def active(self, t: np.ndarray) -> np.ndarray:
        on = (t >= self.t0) & (t < self.t_end)
        if self.kind in ("spikes", "dropouts"):
            on &= np.mod(t - self.t0, self.period) < self.duty * self.period
        return on


@dataclass
class SensorArrays:
    """Per tick and encoder column ([primary 0..n-1, backup 0..n-1]): the sensor model's inputs."""

    gain: np.ndarray
    offset: np.ndarray
    stuck: np.ndarray
    invalid: np.ndarray


def sensor_arrays(faults: Sequence[SensorFault], t: np.ndarray, n: int) -> SensorArrays:
    shape = (t.size, 2 * n)
    out = SensorArrays(np.ones(shape), np.zeros(shape), np.zeros(shape), np.zeros(shape))
    for f in faults:
        if f.joint >= n:
            raise ValueError(f"sensor fault joint {f.joint}: robot has {n} joints")
        col = f.joint + (n if f.encoder == "backup" else 0)
        on = f.active(t)
        if f.kind in ("offset", "spikes", "out_of_range"):
            out.offset[on, col] += f.magnitude
        elif f.kind == "drift":
            out.offset[on, col] += f.magnitude * (t[on] - f.t0)
        elif f.kind == "gain":
            out.gain[on, col] *= 1 + f.magnitude
        elif f.kind == "stuck":
            out.stuck[on, col] = 1
        else:                                  # nan, dropouts
            out.invalid[on, col] = 1
    return out
