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


TICK_JOINT_FIELDS = ("sto_lambda", "sto_alpha", "thr_residual", "thr_disagree", "thr_injection",
                     "range_margin")


@dataclass(frozen=True)
class TickParams:
    """Parameters of the firmware tick: the controller's, then observer and isolation ones.

    Defaults (design.tick_params): STO gains from f+; thresholds 0.22 rad, the paper's
    residual threshold for the shoulder, on every joint; the injection score scaled by
    alpha / 2; 5 consecutive suspect ticks (5 ms) to declare an encoder failed."""

    controller: ControllerParams
    sto_lambda: np.ndarray
    sto_alpha: np.ndarray
    thr_residual: np.ndarray
    thr_disagree: np.ndarray
    thr_injection: np.ndarray
    range_margin: np.ndarray
    persistence: int = 5
    injection_tau: float = 0.2
    evidence_margin: float = 0.1
    sensor_ftc: bool = True

    def with_(self, **changes) -> "TickParams":
        """A copy with some fields changed (scalars broadcast to every joint)."""
        return _with(self, TICK_JOINT_FIELDS, self.sto_lambda.size, changes)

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
        for name in ("sto_lambda", "sto_alpha", "thr_residual", "thr_disagree", "thr_injection"):
            if np.any(getattr(self, name) <= 0):
                raise ValueError(f"tick parameter '{name}': must be > 0, got {getattr(self, name)}")
        if self.persistence < 1 or self.injection_tau <= 0:
            raise ValueError("tick parameters 'persistence' >= 1 and 'injection_tau' > 0 required")
        return p
