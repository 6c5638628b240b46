"""Joint friction models: the seam a new friction model plugs into.

A model is a frozen dataclass of its parameters (one float field per entry of `parameters`,
the robot file's [joints.friction] table, which names it with `model`, default "lugre"),
registered in MODELS.  It declares

    states       internal states per joint (z), laid out joint after joint in the plant's
                 x = [q, qd, z] and in the law's and the observers' estimates (state_layout)
    parameters   its schema: name, unit, bounds and meaning of each parameter (the robot
                 file's checks, the manifest, the docs)
    check()      the cross-field checks the bounds cannot say
    breakaway    the largest torque it holds at rest, N m (the design's friction-error bounds)
    damping      the slope of its force in the joint velocity that acts on the rigid body
                 directly, N m s/rad (the longest period at which the plant's explicit
                 rigid-body step stays stable: ftc_core.design.plant_period_limit)
    at(v, z)     its symbolic terms at joint velocity v and states z: `rate` (z'), `force`
                 (the joint-side torque opposing motion), `update(h)` (z after h with v
                 frozen, exact: the plant's and the law's step), `implicit_update(h)` (a
                 cheaper stable step with the same fixed point: the observers'); the
                 controllers pass exp=, e^x for x <= 0 without a libm call
                 (codegen/exp_polynomial.py), which a model that needs e^x uses
    energy(z)    the energy its states store (the power balance's)
    steady_force(v)  the force once z sits at its fixed point for velocity v
    urdf_dynamics()  its viscous and Coulomb levels, for URDF's <dynamics damping friction>

A model names its intermediate terms by role (LuGre: "stribeck", "rate_coefficient", "rate",
"force", "state"); a call site passes `naming(prog, role=hint, ...)` for the roles it wants as
named temporaries of the generated C, and the others stay inline.

LuGre (Canudas de Wit et al. 1995; the paper's Eqs 3-5) is the first model:

    g(v)  = Fc + (Fs - Fc) exp(-|v/vs|^delta)      Stribeck curve, delta a parameter
    z'    = v - sigma0 |v| z / g(v)                bristle deflection
    F     = sigma0 z + sigma1 z' + sigma2 v        joint-side friction torque

For a frozen velocity v the bristle equation is linear in z, z' = v - a z with
a = sigma0 |v| / g(v) >= 0, so it has an exact update: stiff (a h >> 1 at speed) and still
exact.  This module imports SymPy only when a model's symbolic terms are built, so the robot
file's checks stay light.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cached_property
from typing import Callable, ClassVar

__all__ = ["Parameter", "FrictionModel", "LuGre", "MODELS", "DEFAULT_MODEL", "naming", "joint_states",
           "state_count", "state_offsets"]

Namer = Callable[[object, str], object]


def _inline(expr, role: str):
    return expr


def naming(prog, **hints: str) -> Namer:
    """A namer for a model's terms: a role given here becomes a named temporary of `prog`
    with the hint as its stem; the other roles stay inline."""
    return lambda expr, role: prog.let(expr, hints[role]) if role in hints else expr


@dataclass(frozen=True)
class Parameter:
    """One parameter of a friction model: bounds low < value (strict) or low <= value, and
    value <= high."""
    name: str
    unit: str
    low: float | None
    strict: bool
    high: float
    doc: str

    def bounds(self) -> dict:
        """The keyword bounds of ftc_input.Table.number."""
        out = {"high": self.high}
        if self.low is not None:
            out["above" if self.strict else "low"] = self.low
        return out


@dataclass(frozen=True)
class FrictionModel:
    """The base of friction models (see the module docstring)."""
    kind: ClassVar[str]
    states: ClassVar[int]
    parameters: ClassVar[tuple[Parameter, ...]]

    def check(self) -> tuple[str, str] | None:
        """(field, message) of a cross-field problem, or None."""
        return None

    @property
    def breakaway(self) -> float:
        raise NotImplementedError

    @property
    def damping(self) -> float:
        raise NotImplementedError

    def urdf_dynamics(self) -> tuple[float, float]:
        """URDF's <dynamics damping friction>: its viscous, N m s/rad, and Coulomb, N m, levels."""
        raise NotImplementedError

    def values(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    def at(self, v, z: tuple, name: Namer = _inline, exp: Callable | None = None):
        """The model's terms at velocity v and states z; exp: e^x for x <= 0 where the model
        needs it (None: SymPy's, libm's in C; the controllers pass exp_polynomial's)."""
        raise NotImplementedError

    def energy(self, z: tuple):
        raise NotImplementedError

    def steady_force(self, v):
        raise NotImplementedError


def _exact(value):
    from .trigpoly import exact

    return exact(value)


class _LuGreTerms:
    """LuGre's terms at one joint velocity v and bristle state z (each named on first use)."""

    def __init__(self, model: "LuGre", v, z: tuple, name: Namer, exp: Callable | None = None):
        (self.z,) = z
        self.model, self.v, self.name, self.exp = model, v, name, exp

    @cached_property
    def stribeck(self):
        """g(v) > 0; delta = 2 is written as a square so no pow() is generated."""
        import sympy as sp

        p = self.model
        fc, fs, vs, delta = _exact(p.fc), _exact(p.fs), _exact(p.vs), _exact(p.stribeck_exponent)
        ratio = self.v / vs
        shape = ratio**2 if delta == 2 else sp.Abs(ratio) ** delta
        return self.name(fc + (fs - fc) * (self.exp or sp.exp)(-shape), "stribeck")

    @cached_property
    def rate_coefficient(self):
        """a(v) = sigma0 |v| / g(v): z' = v - a z."""
        import sympy as sp

        return self.name(_exact(self.model.sigma0) * sp.Abs(self.v) / self.stribeck, "rate_coefficient")

    @cached_property
    def rate(self) -> tuple:
        return (self.name(self.v - self.rate_coefficient * self.z, "rate"),)

    @cached_property
    def force(self):
        p = self.model
        return self.name(_exact(p.sigma0) * self.z + _exact(p.sigma1) * self.rate[0] + _exact(p.sigma2) * self.v,
                         "force")

    def update(self, h) -> tuple:
        """Exact z(h) of z' = v - a z with v (so a and g) frozen.

        z(h) = z_ss + (z - z_ss) e^{-a h} with z_ss = v/a = sgn(v) g(v)/sigma0: no division by
        a, so v = 0 needs no special case (sgn 0 = 0, e^0 = 1: z stays, as z' = v = 0 says)."""
        import sympy as sp

        steady = sp.sign(self.v) * self.stribeck / _exact(self.model.sigma0)
        return (self.name(steady + (self.z - steady) * sp.exp(-self.rate_coefficient * h), "state"),)

    def implicit_update(self, h) -> tuple:
        """Implicit Euler, (z + h v) / (1 + h a): stable, with the exact steady state, and one
        exp cheaper than update."""
        return (self.name((self.z + h * self.v) / (1 + h * self.rate_coefficient), "state"),)


@dataclass(frozen=True)
class LuGre(FrictionModel):
    """Joint-side LuGre friction (Canudas de Wit et al. 1995): one bristle state per joint."""

    sigma0: float  # bristle stiffness, N m / rad
    sigma1: float  # bristle damping, N m s / rad
    sigma2: float  # viscous friction, N m s / rad
    fc: float  # Coulomb level, N m
    fs: float  # static (stiction) level, N m
    vs: float  # Stribeck velocity, rad / s
    stribeck_exponent: float

    kind: ClassVar[str] = "lugre"
    states: ClassVar[int] = 1
    parameters: ClassVar[tuple[Parameter, ...]] = (
        Parameter("sigma0", "N m/rad", 0.0, True, 1e9, "bristle stiffness"),
        Parameter("sigma1", "N m s/rad", 0.0, False, 1e6, "bristle damping"),
        Parameter("sigma2", "N m s/rad", 0.0, False, 1e6, "viscous friction"),
        Parameter("fc", "N m", 0.0, True, 1e5, "Coulomb level"),
        Parameter("fs", "N m", None, False, 1e5, "static (stiction) level, >= fc"),
        Parameter("vs", "rad/s", 0.0, True, 100.0, "Stribeck velocity"),
        Parameter("stribeck_exponent", "1", 0.0, True, 10.0, "delta of the Stribeck curve (2 in Canudas "
                  "de Wit et al. 1995; the paper's Eq 5 writes 1)"),
    )

    def check(self) -> tuple[str, str] | None:
        if not self.fs >= self.fc:
            return "fs", f"must be >= fc ({self.fc!r}), got {self.fs!r}"
        return None

    @property
    def breakaway(self) -> float:
        return self.fs

    @property
    def damping(self) -> float:
        """sigma2, the viscous part.  sigma1 damps through z, which the plant step advances
        exactly around the rigid-body step (the ED-7220C's 19-27 N m s/rad do not limit it)."""
        return self.sigma2

    def urdf_dynamics(self) -> tuple[float, float]:
        return self.sigma2, self.fc

    def at(self, v, z: tuple, name: Namer = _inline, exp: Callable | None = None) -> _LuGreTerms:
        return _LuGreTerms(self, v, z, name, exp)

    def energy(self, z: tuple):
        """The bristle spring's 1/2 sigma0 z^2."""
        (zi,) = z
        return _exact(self.sigma0) * zi**2 / 2

    def steady_force(self, v):
        """sgn(v) g(v) + sigma2 v: z at its fixed point, z' = 0."""
        import sympy as sp

        return sp.sign(v) * _LuGreTerms(self, v, (0,), _inline).stribeck + _exact(self.sigma2) * v


MODELS: dict[str, type[FrictionModel]] = {LuGre.kind: LuGre}
DEFAULT_MODEL = LuGre.kind


def state_offsets(joints) -> list[int]:
    """Joint i's first friction state in z, for each joint."""
    out, offset = [], 0
    for joint in joints:
        out.append(offset)
        offset += joint.friction.states
    return out


def state_count(joints) -> int:
    """The length of z: every joint's friction states."""
    return sum(joint.friction.states for joint in joints)


def joint_states(z, joints) -> list[tuple]:
    """z (a vector of state_count entries) split per joint."""
    return [tuple(z[o + k] for k in range(j.friction.states)) for o, j in zip(state_offsets(joints), joints)]
