"""Polynomials in the sines and cosines of the joint angles.

Every kinematic and dynamic quantity of a revolute serial arm is a polynomial in
s_i = sin(q_i) and c_i = cos(q_i) with rational coefficients (the robot's numbers
are read as exact decimals).  Keeping them in SymPy's sparse polynomial ring, in a
canonical form modulo s_i^2 + c_i^2 = 1, makes products fast, makes cancellations
exact (a zero is a zero, not 1e-17) and lets d/dq_i be the chain rule
c_i d/ds_i - s_i d/dc_i.  Simplifying while composing means no trigsimp is ever
called (the toolchain notes measured about 40 s per entry of M for it).
"""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp
from sympy.polys.domains import QQ
from sympy.polys.rings import PolyElement, ring


def exact(value: float) -> sp.Rational:
    """The decimal the user wrote (0.022 -> 11/500), not its binary approximation."""
    return sp.Rational(repr(float(value)))


@dataclass
class TrigRing:
    """The ring QQ[s_1..s_n, c_1..c_n] with the joint-angle chain rule."""

    n: int
    extra: tuple[str, ...] = ()   # further generators (velocities, in proofs), after the c_i

    def __post_init__(self) -> None:
        names = [f"s{i}" for i in range(self.n)] + [f"c{i}" for i in range(self.n)] + list(self.extra)
        self.ring, *gens = ring(",".join(names), QQ)
        self.s = gens[: self.n]
        self.c = gens[self.n : 2 * self.n]
        self.sin_symbols = sp.symbols([f"s{i}" for i in range(self.n)])
        self.cos_symbols = sp.symbols([f"c{i}" for i in range(self.n)])

    def const(self, value) -> PolyElement:
        """An exact constant (int or SymPy Rational) of the ring."""
        r = sp.Rational(value)
        return self.ring(QQ(int(r.p), int(r.q)))

    def reduce(self, p: PolyElement) -> PolyElement:
        """Canonical form: every s_i appears at most to the first power (s^2 -> 1 - c^2)."""
        if not any(m[i] >= 2 for m in p.keys() for i in range(self.n)):
            return p
        out = self.ring.zero
        for monom, coeff in p.terms():
            term = self.ring(coeff)
            exps = list(monom)
            for i in range(self.n):
                k, r = divmod(exps[i], 2)
                exps[i] = r
                if k:
                    term *= (1 - self.c[i] ** 2) ** k
            out += term * self.ring.from_dict({tuple(exps): QQ(1)})
        return out

    def diff_q(self, p: PolyElement, i: int) -> PolyElement:
        """d p / d q_i with ds_i/dq_i = c_i, dc_i/dq_i = -s_i."""
        return self.reduce(p.diff(self.s[i]) * self.c[i] - p.diff(self.c[i]) * self.s[i])

    def to_expr(self, p: PolyElement) -> sp.Expr:
        """The polynomial as a SymPy expression in the symbols s0.., c0.. ."""
        gens = list(self.sin_symbols) + list(self.cos_symbols)
        terms = []
        for monom, coeff in sorted(p.terms()):
            factor = sp.Rational(int(coeff.numerator), int(coeff.denominator))
            for g, e in zip(gens, monom):
                if e:
                    factor *= g**e
            terms.append(factor)
        return sp.Add(*terms)
