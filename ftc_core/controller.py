"""Controller parameters: the vector the generated controller_step reads, by name.

The layout (name, offset, size, unit) comes from the manifest, so firmware and Python
agree by construction.  Default gains come from design.gains_for_bandwidth.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

JOINT_FIELDS = ("k1", "k2", "inertia", "lam", "gamma_f", "leak_f", "f_max", "gamma_rho", "rho_max",
                "tau_max")
FLAG_FIELDS = ("friction_comp", "adapt_f", "adapt_rho")


def _with(params, joint_fields, n: int, changes: dict):
    """replace() with per-joint fields given as scalars or sequences broadcast to n values."""
    fixed = {k: (np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() if k in joint_fields else v)
             for k, v in changes.items()}
    return replace(params, **fixed)


@dataclass(frozen=True)
class ControllerParams:
    """Per-joint arrays (see the manifest's controller.params for units) and on/off flags."""

    k1: np.ndarray
    k2: np.ndarray
    inertia: np.ndarray
    lam: np.ndarray
    gamma_f: np.ndarray
    leak_f: np.ndarray
    f_max: np.ndarray
    gamma_rho: np.ndarray
    rho_max: np.ndarray
    tau_max: np.ndarray
    friction_comp: bool = True
    adapt_f: bool = True
    adapt_rho: bool = False

    def with_(self, **changes) -> "ControllerParams":
        """A copy with some fields changed (scalars broadcast to every joint)."""
        return _with(self, JOINT_FIELDS, self.k1.size, changes)

    def vector(self, layout: list[dict]) -> np.ndarray:
        """Pack into the generated controller's parameter vector, checking every value."""
        size = sum(e["size"] for e in layout)
        p = np.empty(size)
        for entry in layout:
            value = np.asarray(getattr(self, entry["name"]), dtype=float).reshape(-1)
            if value.size != entry["size"] or not np.all(np.isfinite(value)):
                raise ValueError(f"controller parameter '{entry['name']}': expected {entry['size']} "
                                 f"finite values, got {value}")
            p[entry["offset"]:entry["offset"] + entry["size"]] = value
        self.check()
        return p

    def check(self) -> None:
        """Signs and ranges the Lyapunov proof and the projections assume."""
        for name in ("k1", "k2", "inertia", "tau_max"):
            if np.any(getattr(self, name) <= 0):
                raise ValueError(f"controller parameter '{name}': must be > 0, got {getattr(self, name)}")
        for name in ("lam", "gamma_f", "leak_f", "f_max", "gamma_rho", "rho_max"):
            if np.any(getattr(self, name) < 0):
                raise ValueError(f"controller parameter '{name}': must be >= 0, got {getattr(self, name)}")
        if np.any(self.rho_max >= 1):
            raise ValueError(f"controller parameter 'rho_max': must be < 1, got {self.rho_max}")


TICK_JOINT_FIELDS = ("obs_l1", "obs_l2", "obs_l3", "thr_residual", "thr_disagree", "thr_injection",
                     "thr_model", "linear_range", "range_margin", "range_jump", "adapt_deadzone")


@dataclass(frozen=True)
class TickParams:
    """Parameters of the firmware tick: the controller's, then observer and isolation ones.

    Defaults (design.tick_params): a linear extended-state observer per encoder with its
    poles at -80 rad/s, thresholds derived from the encoder resolution and noise (detection,
    the adaptation dead zone) and from the model's uncertainty (blame), 5 consecutive blamed
    ticks (5 ms) to latch an encoder.  design.tick_params(..., threshold=0.22, observer="super_twisting") is the paper's
    configuration."""

    controller: ControllerParams
    obs_l1: np.ndarray
    obs_l2: np.ndarray
    obs_l3: np.ndarray
    thr_residual: np.ndarray
    thr_disagree: np.ndarray
    thr_injection: np.ndarray
    thr_model: np.ndarray
    linear_range: np.ndarray
    range_margin: np.ndarray
    range_jump: np.ndarray
    adapt_deadzone: np.ndarray
    persistence: int = 5
    evidence_window: int = 100
    frozen_ticks: int = 50
    baseline_tau: float = 0.02
    super_twisting: bool = False
    sensor_ftc: bool = True

    def with_(self, **changes) -> "TickParams":
        """A copy with some fields changed (scalars broadcast to every joint)."""
        return _with(self, TICK_JOINT_FIELDS, self.obs_l1.size, changes)

    def vector(self, layout: list[dict]) -> np.ndarray:
        own = {e["name"] for e in layout} - set(JOINT_FIELDS) - set(FLAG_FIELDS)
        base = [e for e in layout if e["name"] not in own]
        p = np.empty(sum(e["size"] for e in layout))
        p[:sum(e["size"] for e in base)] = self.controller.vector(base)
        for entry in layout:
            if entry["name"] in own:
                value = np.asarray(getattr(self, entry["name"]), dtype=float).reshape(-1)
                if value.size != entry["size"] or not np.all(np.isfinite(value)):
                    raise ValueError(f"tick parameter '{entry['name']}': expected {entry['size']} finite "
                                     f"values, got {value}")
                p[entry["offset"]:entry["offset"] + entry["size"]] = value
        for name in ("obs_l1", "obs_l2", "thr_residual", "thr_disagree", "thr_injection", "thr_model"):
            if np.any(getattr(self, name) <= 0):
                raise ValueError(f"tick parameter '{name}': must be > 0, got {getattr(self, name)}")
        if np.any(self.obs_l3 < 0):
            raise ValueError(f"tick parameter 'obs_l3': must be >= 0, got {self.obs_l3}")
        if self.persistence < 1 or self.frozen_ticks < 1 or self.baseline_tau <= 0:
            raise ValueError("tick parameters 'persistence' >= 1, 'frozen_ticks' >= 1 and 'baseline_tau' > 0 required")
        return p
