"""The firmware tick's parameters and state as typed records, one per joint.

The tick's own parameters are declared here (TICK_JOINT_PARAMS, TICK_FLAG_PARAMS: the
manifest's and the runtime's names), and JointParams has a field per declared name; its state
is declared in codegen/ftc_tick.py (STATE: q1p, cntp, ...).  The records read the vectors p and
s by the layouts, so a stage writes `params.thr_disagree` and `memory.primary.count` rather than
indexing by name, and `pack_state` writes the state after the tick back in the layout's order.
A state entry the records do not know, or a parameter the layout lacks, stops the generation
with one line."""
from __future__ import annotations

from dataclasses import dataclass, fields, make_dataclass
from typing import Callable, Generic, TypeVar

import sympy as sp

from .control_laws import NONNEGATIVE, POSITIVE, Param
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


# The tick's parameters beyond the controller's (control_laws.Param): per joint, then the flags
# shared by all joints (ftc_tick.param_layout appends them to the controller's layout).
TICK_JOINT_PARAMS = [
    Param("obs_l1", "1/s", "observer position gain l1 (super-twisting: lambda, rad^0.5/s)", bounds=POSITIVE),
    Param("obs_l2", "1/s^2", "observer velocity gain l2 (super-twisting: alpha, rad/s^2)", bounds=POSITIVE),
    Param("obs_l3", "1/s^3", "observer disturbance gain l3 (0 for the super-twisting observer)", bounds=NONNEGATIVE),
    Param("obs_deadband", "rad", "observer: an output error inside +-this corrects nothing, while the reference "
          "moves (design: a third of a count)", bounds=NONNEGATIVE),
    Param("thr_residual", "rad", "blame: |R| of an encoder beyond the other's by this much", bounds=POSITIVE),
    Param("thr_disagree", "rad", "detection: |y_primary - y_backup| beyond this", bounds=POSITIVE),
    Param("thr_injection", "rad/s^2", "blame: |d - baseline| of an observer beyond the other's by this much",
          bounds=POSITIVE),
    Param("thr_model", "rad/s^2", "blame: |d| of an observer beyond the other's by this much, the other's "
          "within it (the model's bound)",
          bounds=POSITIVE),
    Param("linear_range", "rad", "the model test blames the inactive encoder only while |D| is below this "
          "(first-order model shift)"),
    Param("velocity_range", "rad/s", "... and while the observers' velocities differ by less than this "
          "(the Coriolis terms at the feedback's velocity)"),
    Param("range_margin", "rad", "readings outside [q_min - margin, q_max + margin] are invalid ..."),
    Param("range_jump", "rad", "... unless within this of their observer's prediction (the joint is there)"),
    Param("adapt_deadzone", "rad", "rho_hat adapts only while |q_fb - q_d| exceeds this"),
]
TICK_FLAG_PARAMS = [
    Param("persistence", "ticks", "consecutive blamed ticks before an encoder is latched failed", default=5,
          bounds={"ge": 1}),
    Param("evidence_window", "ticks", "the residual and injection tests blame only while the detection's age "
          "(up one per detected tick, down one per agreeing tick) is within this", default=100),
    Param("frozen_ticks", "ticks", "f_hat holds, and the law's friction takes the joint at rest, once the feeding "
          "reading is unchanged this long; no encoder is blamed while the other's is", default=50,
          bounds={"ge": 1}),
    Param("baseline_tau", "s", "time constant of the observers' common injection baseline", default=0.02,
          bounds=POSITIVE),
    Param("super_twisting", "0/1", "observer: 1 the paper's super-twisting, 0 the linear extended-state",
          default=False),
    Param("sensor_ftc", "0/1", "isolation and switching on (off: the primary always feeds back)", default=True),
]


def _observer_gains(params) -> ObserverGains:
    """The joint's observer gains and kind."""
    return ObserverGains(params.obs_l1, params.obs_l2, params.obs_l3, params.super_twisting, params.obs_deadband)


# One joint's sensor-FTC parameters, a field per declared name: TICK_JOINT_PARAMS at the
# joint's index, the TICK_FLAG_PARAMS shared by all joints, and the servo period dt.
JointParams = make_dataclass(
    "JointParams", [(param.name, sp.Expr) for param in TICK_JOINT_PARAMS + TICK_FLAG_PARAMS] + [("dt", sp.Expr)],
    frozen=True, namespace={"observer_gains": property(_observer_gains)})


@dataclass(frozen=True)
class EncoderMemory:
    """One encoder's part of a joint's tick state."""
    observer: ObserverState   # q1, q2, d of its observer (q1p, q2p, dp)
    count: sp.Expr            # consecutive suspect ticks (cntp)
    failed: sp.Expr           # 0/1, latched failed (failp)
    last_reading: sp.Expr     # rad, its last valid reading (ylp)
    ticks_unchanged: sp.Expr  # ticks that reading has not changed (nfp)


@dataclass(frozen=True)
class JointMemory:
    """One joint's tick state, but the law's own (z_hat, f_hat, rho_hat: the law reads and
    writes it as its vector xc)."""
    encoders: Pair[EncoderMemory]
    z_other: tuple            # the non-feeding observer's friction states (LuGre: its bristle)
    baseline: sp.Expr         # the observers' common injection baseline (base)
    detection_age: sp.Expr    # ticks: up one per detected tick, down one per agreeing tick (ndet)
    active: sp.Expr           # 0/1: 1 the backup is the active encoder
    torque_seen: sp.Expr      # 0/1: this detection has seen an unknown torque reach both observers (tqs)


# JointMemory's fields (but encoders) -> the layout's names; EncoderMemory's -> their stems
JOINT_NAMES = {"z_other": "z_other", "baseline": "base", "detection_age": "ndet", "active": "active", "torque_seen": "tqs"}
FRICTION_FIELDS = ("z_other",)     # layout names whose entries are per friction state, not per joint
OBSERVER_STEMS = ("q1", "q2", "d")
ENCODER_STEMS = ("cnt", "fail", "yl", "nf")


def joint_params(p: sp.Matrix, layout: list[dict], i: int, n: int, dt) -> JointParams:
    """Joint i's view of the tick's entries of the parameter vector p (`layout`: the tick's
    param_layout; entries n long are per joint, the others flags)."""
    wanted = {f.name for f in fields(JointParams)} - {"dt"}
    values = {e["name"]: p[e["offset"] + (i if e["size"] == n else 0), 0] for e in layout if e["name"] in wanted}
    missing = wanted - set(values)
    if missing:
        raise ValueError(f"{WHERE} param_layout: no entry {sorted(missing)[0]!r} (codegen/tick_state.py TICK_JOINT_PARAMS)")
    return JointParams(**values, dt=dt)


def _blocks(s: sp.Matrix, layout: list[dict]) -> dict:
    return {e["name"]: s[e["offset"]:e["offset"] + e["size"], 0] for e in layout}


def joint_memory(s: sp.Matrix, layout: list[dict], i: int, friction_slots: tuple[int, int] | None = None) -> JointMemory:
    """Joint i's view of the tick state s (`layout`: the tick's state_layout; friction_slots:
    its friction states' first index and count in z_other, default (i, 1))."""
    block = _blocks(s, layout)
    first, count = friction_slots or (i, 1)

    def entry(name: str) -> sp.Matrix:
        if name not in block:
            raise ValueError(f"{WHERE} STATE: no entry {name!r} (codegen/tick_state.py reads it)")
        return block[name]

    def value(name: str):
        return tuple(entry(name)[first:first + count]) if name in FRICTION_FIELDS else entry(name)[i]
    encoders = Pair(*(EncoderMemory(ObserverState(*(value(stem + t) for stem in OBSERVER_STEMS)),
                                    *(value(stem + t) for stem in ENCODER_STEMS)) for t in ENCODER_SUFFIXES))
    return JointMemory(encoders, **{field: value(name) for field, name in JOINT_NAMES.items()})


def _named(memory: JointMemory) -> dict:
    """The layout's name of each of a joint's values."""
    named = {name: getattr(memory, field) for field, name in JOINT_NAMES.items()}
    for t, encoder in zip(ENCODER_SUFFIXES, memory.encoders):
        named.update({stem + t: value for stem, value in zip(OBSERVER_STEMS, (encoder.observer.q1, encoder.observer.q2,
                                                                              encoder.observer.d))})
        named.update({stem + t: value for stem, value in zip(ENCODER_STEMS, (
            encoder.count, encoder.failed, encoder.last_reading, encoder.ticks_unchanged))})
    return named


def pack_state(layout: list[dict], joints: list[JointMemory], law_state: sp.Matrix, law_layout: list[dict]) -> sp.Matrix:
    """The tick state vector in `layout`'s order from each joint's record and the law's state
    xc (`law_layout`: its entries)."""
    law = _blocks(law_state, law_layout)
    named = [_named(memory) for memory in joints]
    values = []
    for entry in layout:
        name = entry["name"]
        if name in law:
            values.extend(law[name])
        elif name in FRICTION_FIELDS:
            values.extend(value for joint in named for value in joint[name])
        elif name in named[0]:
            values.extend(joint[name] for joint in named)
        else:
            raise ValueError(f"{WHERE} STATE: entry {name!r} has no field in codegen/tick_state.py")
    return sp.Matrix(values)


def law_state(s: sp.Matrix, layout: list[dict], law_layout: list[dict]) -> sp.Matrix:
    """The law's state xc within the tick state s, in the law's order."""
    block = _blocks(s, layout)
    return sp.Matrix.vstack(*(block[entry["name"]] for entry in law_layout))
