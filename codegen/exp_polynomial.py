"""e^x for x <= 0 without a libm call: the controllers' Stribeck curve, g(v) = Fc + (Fs - Fc) e^{-(v/vs)^2}.

The firmware tick evaluates ten Stribeck exponentials a period (the law's friction model and the
other observer's, on each of the ED-7220C's joints), the controller step five.  A libm call is
dear there: glibc's exp took 509 of the tick's 6,503 x86 instructions, and on x86-64 every call
clobbers all sixteen vector registers, so the values live across it are spilled around it; on the
Cortex-M4F newlib's expf sits behind an errno wrapper (the tick's ten calls cost 474 instructions
more than the polynomials that replaced them, `make firmware`).

polynomial_exp(x) = p(t)^8 with t = max(x/8, -CLAMP/8) and p the degree-10 Chebyshev fit of e^t
on [-CLAMP/8, 0] (mpmath at 40 digits, so every machine writes the same coefficients): a
product and a select for t, 10 products and 10 sums, and 3 squarings.  It is within MAX_ERROR
of e^x for every x <= 0: the clamp's e^{-20} = 2.1e-9 dominates, the fit's own error is 9e-11
before the squarings multiply it by 8 (tests/test_exp_polynomial.py measures it, in double and
in float).  In a float build the float rounding dominates: 3.9e-7, where expf is within 1.4e-7
(four squarings and degree 8, two operations fewer, gave 7.9e-7).  On the Stribeck term
(Fs - Fc) e^x that is at most 2.1e-9 (Fs - Fc): a model error 10^8 times below the +-50 %
friction error the controller is designed for.

Only the controllers' friction models use it (control_laws, the tick's other observer); the
plant, the dynamics functions and their references keep libm's exp.
"""
from __future__ import annotations

from functools import lru_cache

CLAMP = 20          # e^x is taken as e^{-CLAMP} below x = -CLAMP
HALVINGS = 3        # e^x = (e^{x/8})^8
DEGREE = 10
MAX_ERROR = 2.1e-9  # |polynomial_exp(x) - e^x| over x <= 0, double (the clamp's e^{-20})


@lru_cache(maxsize=None)
def coefficients() -> tuple[float, ...]:
    """p's coefficients, highest degree first, each the double nearest mpmath's."""
    import mpmath

    with mpmath.workdps(40):
        fit = mpmath.chebyfit(mpmath.exp, [-mpmath.mpf(CLAMP) / 2**HALVINGS, 0], DEGREE + 1)
    return tuple(float(c) for c in fit)


def polynomial_exp(x):
    """e^x, x <= 0, as SymPy: p(t)^8, p in Horner form (module docstring)."""
    import sympy as sp

    from .trigpoly import exact

    # the scale inside the Max, so that t is one node: outside, SymPy would spread 1/8 over
    # every Horner step (a product more each)
    t = sp.Max(x / 2**HALVINGS, sp.Rational(-CLAMP, 2**HALVINGS))
    p = sp.Integer(0)
    for c in coefficients():
        p = p * t + exact(c)
    return p ** (2**HALVINGS)
