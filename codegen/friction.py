"""LuGre friction per joint (Canudas de Wit et al. 1995; the paper's Eqs 3-5).

    g(v)  = Fc + (Fs - Fc) exp(-|v/vs|^delta)      Stribeck curve, delta a parameter
    z'    = v - sigma0 |v| z / g(v)                bristle deflection
    F     = sigma0 z + sigma1 z' + sigma2 v        joint-side friction torque

For a frozen velocity v the bristle equation is linear in z, z' = v - a z with
a = sigma0 |v| / g(v) >= 0, so it has the exact update used by the plant step
(bristle_update): stiff (a h >> 1 at speed) and still exact.
"""
from __future__ import annotations

import sympy as sp

from .robot_description import Friction
from .trigpoly import exact


def stribeck(p: Friction, v: sp.Expr) -> sp.Expr:
    """g(v) > 0; delta = 2 is written as a square so no pow() is generated."""
    fc, fs, vs, delta = exact(p.fc), exact(p.fs), exact(p.vs), exact(p.stribeck_exponent)
    ratio = v / vs
    shape = ratio**2 if delta == 2 else sp.Abs(ratio) ** delta
    return fc + (fs - fc) * sp.exp(-shape)


def bristle_rate_coefficient(p: Friction, v: sp.Expr, g: sp.Expr) -> sp.Expr:
    """a(v) = sigma0 |v| / g(v): z' = v - a z."""
    return exact(p.sigma0) * sp.Abs(v) / g


def bristle_rate(p: Friction, v: sp.Expr, z: sp.Expr, g: sp.Expr) -> sp.Expr:
    return v - bristle_rate_coefficient(p, v, g) * z


def friction_force(p: Friction, v: sp.Expr, z: sp.Expr, zdot: sp.Expr) -> sp.Expr:
    return exact(p.sigma0) * z + exact(p.sigma1) * zdot + exact(p.sigma2) * v


def bristle_update(p: Friction, v: sp.Expr, z: sp.Expr, g: sp.Expr, a: sp.Expr, h: sp.Expr) -> sp.Expr:
    """Exact z(h) of z' = v - a z with v (so a and g) frozen.

    z(h) = z_ss + (z - z_ss) e^{-a h} with z_ss = v/a = sgn(v) g(v)/sigma0: no division by a,
    so v = 0 needs no special case (sgn 0 = 0, e^0 = 1: z stays, as z' = v = 0 says)."""
    steady = sp.sign(v) * g / exact(p.sigma0)
    return steady + (z - steady) * sp.exp(-a * h)
