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
    """The 0/1 or of 0/1 flags: 1 - prod(1 - f)."""
    out = sp.Integer(1)
    for f in flags:
        out *= 1 - f
    return 1 - out
