"""The firmware tick's parameters and state as typed records, one per joint.

codegen/ftc_tick.py declares the layouts (the manifest's and the runtime's names: q1p, cntp,
thr_disagree, ...); the records here read the vectors p and s by those layouts, so a stage
writes `params.thr_disagree` and `memory.primary.count` rather than indexing by name, and
`pack_state` writes the state after the tick back in the layout's order.  A state entry the
records do not know, or a record field the layouts lack, stops the generation with one line (a
new parameter is read once JointParams has a field of its name)."""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable, Generic, TypeVar

import sympy as sp

from .observers import ObserverGains, ObserverState

T = TypeVar("T")
WHERE = "codegen/ftc_tick.py"
ENCODER_SUFFIXES = ("p", "b")       # the layout names' suffix of the primary's, the backup's entries


@dataclass(frozen=True)
class Pair(Generic[T]):
    """One value per encoder of a joint: the primary's and the backup's."""
    primary: T
    backup: T

    def __iter__(self):
        return iter((self.primary, self.backup))


def per_encoder(fn: Callable[..., T], *pairs: Pair) -> Pair[T]:
    """fn of the primary's values of `pairs`, then of the backup's (the order a stage binds its
    values in the Program, which the generated C follows)."""
    primary = fn(*(pair.primary for pair in pairs))
    return Pair(primary, fn(*(pair.backup for pair in pairs)))


@dataclass(frozen=True)
class JointParams:
    """One joint's sensor-FTC parameters: TICK_JOINT_PARAMS at the joint's index, the
    TICK_FLAG_PARAMS shared by all joints (ftc_tick.py documents each), and the servo period."""
    obs_l1: sp.Expr
    obs_l2: sp.Expr
    obs_l3: sp.Expr
    thr_residual: sp.Expr
    thr_disagree: sp.Expr
    thr_injection: sp.Expr
    thr_model: sp.Expr
    linear_range: sp.Expr
    range_margin: sp.Expr
    range_jump: sp.Expr
    adapt_deadzone: sp.Expr
    persistence: sp.Expr
    evidence_window: sp.Expr
    frozen_ticks: sp.Expr
    baseline_tau: sp.Expr
    super_twisting: sp.Expr
    sensor_ftc: sp.Expr
    dt: sp.Expr

    @property
    def observer_gains(self) -> ObserverGains:
        """The joint's observer gains and kind."""
        return ObserverGains(self.obs_l1, self.obs_l2, self.obs_l3, self.super_twisting)


@dataclass(frozen=True)
class EncoderMemory:
    """One encoder's part of a joint's tick state."""
    observer: ObserverState   # q1, q2, d of its observer (q1p, q2p, dp)
    count: sp.Expr            # consecutive suspect ticks (cntp)
    failed: sp.Expr           # 0/1, latched failed (failp)
    time_failed: sp.Expr      # s, the time it latched, -1 never (tfailp)


@dataclass(frozen=True)
class JointMemory:
    """One joint's tick state, but the law's own (z_hat, f_hat, rho_hat: the law reads and
    writes it as its vector xc)."""
    encoders: Pair[EncoderMemory]
    z_other: sp.Expr          # the non-feeding observer's LuGre bristle state
    y_fed: sp.Expr            # the last valid reading fed back
    ticks_unchanged: sp.Expr  # ticks it has not changed (nfrozen)
    baseline: sp.Expr         # the observers' common injection baseline (base)
    ticks_detected: sp.Expr   # ticks the current detection has lasted (ndet)
    active: sp.Expr           # 0/1: 1 the backup is the active encoder


# JointMemory's fields (but encoders) -> the layout's names; EncoderMemory's -> their stems
JOINT_NAMES = {"z_other": "z_other", "y_fed": "y_fed", "ticks_unchanged": "nfrozen", "baseline": "base",
               "ticks_detected": "ndet", "active": "active"}
OBSERVER_STEMS = ("q1", "q2", "d")
ENCODER_STEMS = ("cnt", "fail", "tfail")
CLOCK_NAME = "time"


def joint_params(p: sp.Matrix, layout: list[dict], i: int, n: int, dt) -> JointParams:
    """Joint i's view of the tick's entries of the parameter vector p (`layout`: the tick's
    param_layout; entries n long are per joint, the others flags)."""
    wanted = {f.name for f in fields(JointParams)} - {"dt"}
    values = {e["name"]: p[e["offset"] + (i if e["size"] == n else 0), 0] for e in layout if e["name"] in wanted}
    missing = wanted - set(values)
    if missing:
        raise ValueError(f"{WHERE} TICK_JOINT_PARAMS/TICK_FLAG_PARAMS: no entry {sorted(missing)[0]!r}")
    return JointParams(**values, dt=dt)


def _blocks(s: sp.Matrix, layout: list[dict]) -> dict:
    return {e["name"]: s[e["offset"]:e["offset"] + e["size"], 0] for e in layout}


def joint_memory(s: sp.Matrix, layout: list[dict], i: int) -> JointMemory:
    """Joint i's view of the tick state s (`layout`: the tick's state_layout)."""
    block = _blocks(s, layout)

    def value(name: str) -> sp.Expr:
        if name not in block:
            raise ValueError(f"{WHERE} STATE: no entry {name!r} (codegen/tick_state.py reads it)")
        return block[name][i]
    encoders = Pair(*(EncoderMemory(ObserverState(*(value(stem + t) for stem in OBSERVER_STEMS)),
                                    *(value(stem + t) for stem in ENCODER_STEMS)) for t in ENCODER_SUFFIXES))
    return JointMemory(encoders, **{field: value(name) for field, name in JOINT_NAMES.items()})


def clock(s: sp.Matrix, layout: list[dict]) -> sp.Expr:
    """The tick's time, s, at the tick's start."""
    return _blocks(s, layout)[CLOCK_NAME][0]


def _named(memory: JointMemory) -> dict:
    """The layout's name of each of a joint's values."""
    named = {name: getattr(memory, field) for field, name in JOINT_NAMES.items()}
    for t, encoder in zip(ENCODER_SUFFIXES, memory.encoders):
        named.update({stem + t: value for stem, value in zip(OBSERVER_STEMS, (encoder.observer.q1, encoder.observer.q2,
                                                                              encoder.observer.d))})
        named.update({stem + t: value for stem, value in zip(ENCODER_STEMS, (encoder.count, encoder.failed,
                                                                             encoder.time_failed))})
    return named


def pack_state(layout: list[dict], joints: list[JointMemory], law_state: sp.Matrix, law_layout: list[dict],
               time) -> sp.Matrix:
    """The tick state vector in `layout`'s order from each joint's record, the law's state
    xc (`law_layout`: its entries) and the clock."""
    law = _blocks(law_state, law_layout)
    named = [_named(memory) for memory in joints]
    values = []
    for entry in layout:
        name = entry["name"]
        if name == CLOCK_NAME:
            values.append(time)
        elif name in law:
            values.extend(law[name])
        elif name in named[0]:
            values.extend(joint[name] for joint in named)
        else:
            raise ValueError(f"{WHERE} STATE: entry {name!r} has no field in codegen/tick_state.py")
    return sp.Matrix(values)


def law_state(s: sp.Matrix, layout: list[dict], law_layout: list[dict]) -> sp.Matrix:
    """The law's state xc within the tick state s, in the law's order."""
    block = _blocks(s, layout)
    return sp.Matrix.vstack(*(block[entry["name"]] for entry in law_layout))
