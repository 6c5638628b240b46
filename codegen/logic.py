"""0/1 flags and branch-free choices for generated decision logic (the firmware tick).

A flag is a SymPy expression that is exactly 0 or 1; CasADi writes Piecewise as a
conditional and the rest as arithmetic, so no choice calls libm."""
from __future__ import annotations

import sympy as sp


def flag(cond) -> sp.Expr:
    """1 where cond holds, else 0 (NaN compares false)."""
    return sp.Piecewise((1, cond), (0, True))


def guard(c, a, b) -> sp.Expr:
    """c ? a : b as a real branch: a NaN in the branch not taken never propagates."""
    return sp.Piecewise((a, c > sp.Rational(1, 2)), (b, True))


def select(c, a, b) -> sp.Expr:
    """c ? a : b for a 0/1 flag c and finite a, b, as arithmetic: b + c (a - b)."""
    return b + c * (a - b)


def either(*flags) -> sp.Expr:
    """The 0/1 or of 0/1 flags: their Max, which the C writes as selects (export.select_min_max);
    the product form 1 - prod(1 - f) gives the same values at 2-3 more operations per flag (the
    Panda's tick 11,958 -> 11,731 instructions)."""
    return sp.Max(*flags)
