"""The per-encoder observer of the firmware tick, run on the model dynamics:

    e = y - q1,  q1' = q2 + l1 phi1(e),  q2' = a_model + d + l2 phi2(e),  d' = l3 e

  - linear extended-state observer (super_twisting = 0): phi1 = phi2 = e, poles at -omega_o
    (ftc_core.design.linear_observer_gains); d estimates the acceleration the model misses
    (the equivalent output injection);
  - either corrected by the output error beyond a dead band, e - clamp(e, -b, b): a quantised
    reading is anywhere within half a count of the truth, so an error inside the band says
    nothing the model does not, and correcting by it only feeds the quantisation into the
    velocity estimate.  b is the obs_deadband parameter (ftc_core.design.tick_params: a third
    of a count for the linear observers, 0 for the paper's), and codegen/ftc_tick.py opens the
    band only while the joint's reference moves (b = 0: the plain observers);
  - the paper's super-twisting observer (super_twisting = 1, Eqs 44-45): phi1 = |e|^1/2 sgn e,
    phi2 = sgn e, l3 = 0.
The choice is a parameter of the generated code (one C function serves both).  Explicit
Euler over the servo period: `estimate` is the corrected estimate now (what the feedback
reads), `advance` the state one period on."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from .logic import select
from .program import Program


@dataclass(frozen=True)
class ObserverGains:
    """One joint's gains and the observer's kind (0/1 super_twisting)."""
    l1: sp.Expr
    l2: sp.Expr
    l3: sp.Expr
    super_twisting: sp.Expr
    deadband: sp.Expr     # rad: the output error inside +-deadband corrects nothing


@dataclass(frozen=True)
class ObserverState:
    q1: sp.Expr       # position estimate, rad
    q2: sp.Expr       # velocity estimate, rad/s
    d: sp.Expr        # unmodelled acceleration, rad/s^2


@dataclass(frozen=True)
class Correction:
    """The output error e the observer is corrected by (0 while its reading is held back) and
    its injections phi1(e), phi2(e)."""
    error: sp.Expr
    phi1: sp.Expr
    phi2: sp.Expr


def correction(prog: Program, error: sp.Expr, gains: ObserverGains) -> Correction:
    """phi1(e), phi2(e) of the chosen observer for the output error e (already let-bound),
    taken beyond the dead band."""
    error = prog.let(error - sp.Min(sp.Max(error, -gains.deadband), gains.deadband), "edb")
    sgn = sp.sign(error)
    phi1 = prog.let(select(gains.super_twisting, sp.sqrt(sp.Abs(error)) * sgn, error), "p1")
    phi2 = prog.let(select(gains.super_twisting, sgn, error), "p2")
    return Correction(error, phi1, phi2)


def estimate(prog: Program, state: ObserverState, correction: Correction, gains: ObserverGains, dt) -> tuple:
    """(q, v): the estimate after this tick's correction, before the model's acceleration."""
    return (prog.let(state.q1 + dt * gains.l1 * correction.phi1, "qh"),
            prog.let(state.q2 + dt * gains.l2 * correction.phi2, "vh"))


def advance(state: ObserverState, acceleration, correction: Correction, gains: ObserverGains,
            dt) -> ObserverState:
    """The state one period on, with the model's acceleration at this tick."""
    return ObserverState(state.q1 + dt * (state.q2 + gains.l1 * correction.phi1),
                         state.q2 + dt * (acceleration + state.d + gains.l2 * correction.phi2),
                         state.d + dt * gains.l3 * correction.error)
