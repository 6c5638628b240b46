"""sin and cos of a joint angle without a libm call: the firmware tick's rigid-body model.

The firmware tick evaluates the sines and cosines of the joint angles its model needs once a
period (the ED-7220C's: three angles, six calls).  A libm call is dear there, as for the Stribeck
exponential (codegen/exp_polynomial.py): on x86-64 every call clobbers all sixteen vector
registers, so the values live across it are spilled around it, and on the Cortex-M4F newlib's
sinf and cosf each reduce their argument on their own.

sin_cos(x) reduces once, r = x - 2 pi k with k = floor(x / (2 pi) + 1/2), so r is in [-pi, pi]
(for a joint within +-pi, k = 0 and r is x exactly), then sin x = r P(r^2) and cos x = Q(r^2),
P and Q the degree-DEGREE Chebyshev fits of sin(sqrt u)/sqrt u and cos(sqrt u) on
[0, (pi + MARGIN)^2] (mpmath at 40 digits, so every machine writes the same coefficients).
That is two products, two sums, a floor and a clamp for r, a square, and 4 DEGREE + 1 operations
for the two polynomials: 36 operations and a floor, where libm makes two calls.  The fits are
within 2.1e-11 (sin) and 1.2e-10 (cos) of the functions on [-pi, pi]; the reduction adds
k ulp(2 pi), 2.4e-16 per turn of the joint, in double.  In a float build the float rounding
dominates: 9.0e-7 (sinf: 6e-8), measured by tests/test_trig_polynomial.py.  On the model M(q),
C(q, v), G(q) that is a relative error of about 1e-10 (1e-6 in float), far below the +-20 % of
mass the controller is designed for.  The clamp of r to the fits' interval keeps both values
within [-1, 1] (to the fits' error) for any finite x: the firmware fuzz test feeds the tick states
of 1e15, where in float x - 2 pi k is all rounding error and the polynomials overflowed.

Only the tick uses it (its law and its observers share one set of trig).  The plant, the
dynamics functions and their references keep libm's sin and cos, and so does the controller
step: in both functions (before the clamp) the polynomials took the 7-DoF Panda's C from 392.9
to 401.9 KiB, over issue 13's 400 (tests/test_urdf.py); the tick alone takes it to 397.9.  In
the controller step they would have cut the ED-7220C's 2,001 instructions to 1,785 and the
Panda's 5,271 to 4,817.  Measured when it came in (bench/panda.py, callgrind; make firmware,
qemu): the ED-7220C's tick 5,836 -> 5,669 instructions (5,630 without the clamp), on the
Cortex-M4F 73.0 -> 71.1 us; the Panda's tick 11,691 -> 11,397.  In a float build floorf is a
newlib call on the Cortex-M4F (no rounding instruction); an inline floor in the prelude saved
0.15 us there and was left out.
"""
from __future__ import annotations

import math
from functools import lru_cache

DEGREE = 7          # in u = r^2: sin to degree 15 in r, cos to 14
MARGIN = 1e-3       # rad: the fits reach beyond pi by this, for the rounding of r at k's steps
MAX_ERROR = 1.2e-10  # |sin_cos(x) - (sin x, cos x)| over a few turns, double (cos's fit)


@lru_cache(maxsize=None)
def coefficients() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """P's and Q's coefficients, highest degree first, each the double nearest mpmath's."""
    import mpmath

    with mpmath.workdps(40):
        top = (mpmath.pi + mpmath.mpf(MARGIN)) ** 2
        sinc = lambda u: mpmath.sin(mpmath.sqrt(u)) / mpmath.sqrt(u) if u > 0 else mpmath.mpf(1)
        cos = lambda u: mpmath.cos(mpmath.sqrt(u))
        return tuple(tuple(float(c) for c in mpmath.chebyfit(f, [0, top], DEGREE + 1)) for f in (sinc, cos))


def sin_cos(prog, x, hint: str = "tr"):
    """(sin x, cos x) as SymPy, their shared reduction named in `prog` (module docstring)."""
    import sympy as sp

    from .trigpoly import exact

    turns = prog.let(sp.floor(x * exact(1 / (2 * math.pi)) + sp.Rational(1, 2)), f"{hint}k")
    # within the fits' interval for any finite x: beyond about 1e7 rad in float (1e15 in double)
    # x - 2 pi k is rounding error, and a polynomial of it would overflow where libm stays in [-1, 1]
    edge = exact(math.pi + MARGIN)
    r = prog.let(sp.Min(sp.Max(x - exact(2 * math.pi) * turns, -edge), edge), f"{hint}r")
    u = prog.let(r * r, f"{hint}u")

    def horner(coeffs):
        value = sp.Integer(0)
        for c in coeffs:
            value = value * u + exact(c)
        return value
    sin_fit, cos_fit = coefficients()
    return r * horner(sin_fit), horner(cos_fit)
