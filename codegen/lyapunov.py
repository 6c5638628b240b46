"""Generation-time proof that the control law does what its Lyapunov function says.

For the exact model (F_hat = F), a constant additive fault f and a constant loss of
effectiveness rho, with adaptation on, no leakage and no active saturation or
projection, SymPy expands

    V  = 1/2 e1' Lambda e1 + 1/2 e2' M(q) e2 + 1/2 f~' Gamma_f^-1 f~ + 1/2 rho~' gamma_rho^-1 rho~
    V' = e1' Lambda e1' + e2' M e2' + 1/2 e2' M' e2 - f~' Gamma_f^-1 f_hat' - rho~' gamma_rho^-1 rho_hat'

along the closed loop built from the same law that is exported (control_laws.py), with
every gain a free positive symbol and M, C the robot's own trig polynomials, and
requires V' + e1' Lambda K1 e1 + e2' Kd e2 to be identically zero, Kd = J K2 + kd_mass M(q)
(positive definite).  It also checks M' - 2C skew-symmetric exactly.  Generation stops if
either fails.

The adaptation is proven with gamma_mass = 0 (Gamma_f constant).  With gamma_mass > 0,
Gamma_f(q) = gamma_f + gamma_mass M(q) moves with the configuration: f_hat' = Gamma_f(q) e2
still cancels the cross term e2' f~, and V' gains 1/2 f~' (d/dt Gamma_f(q)^-1) f~, zero at rest
but not sign-definite in motion.  The manifest's proof record says so.
"""
from __future__ import annotations

import sympy as sp

from .control_laws import Gains, backstepping_torque, tracking_errors
from .dynamics import RigidBodyModel
from .lagrange import LagrangeModel


class ProofError(RuntimeError):
    """The derived law does not give the claimed Lyapunov derivative."""


def _vec(name: str, n: int) -> sp.Matrix:
    return sp.Matrix(sp.symbols(f"{name}0:{n}", real=True))


def mass_derivative(model: LagrangeModel, v: sp.Matrix) -> sp.Matrix:
    """dM/dt = sum_k dM/dq_k v_k."""
    n = model.robot.n
    return sp.Matrix(n, n, lambda i, j: sp.Add(*[model.expr(model.dmass[k][i][j], False) * v[k]
                                                  for k in range(n)]))


def prove(model: RigidBodyModel) -> dict:
    n = model.robot.n
    g = Gains.symbols(n)
    g.friction_comp = g.adapt_f = g.adapt_rho = sp.Integer(1)
    e1, e2, qd_d, qdd_d = _vec("e1_", n), _vec("e2_", n), _vec("qdd", n), _vec("qddd", n)
    f, f_hat, rho, rho_hat = _vec("f", n), _vec("fh", n), _vec("rho", n), _vec("rhoh", n)
    friction = _vec("F", n)
    tau_c = _vec("T", n)                       # stands for the law's torque until substituted
    alpha1 = qd_d - g.k1.multiply_elementwise(e1)
    v = e2 + alpha1                            # the true joint velocity
    q_d = sp.zeros(n, 1)                       # e1 = q - q_d; only differences enter below
    _, e2_check, alpha1_check, alpha1_dot = tracking_errors(e1, v, q_d, qd_d, qdd_d, g)
    assert sp.expand(e2_check - e2) == sp.zeros(n, 1) and alpha1_check == alpha1

    if isinstance(model, LagrangeModel):
        m, coriolis, grav = model.mass_expr(False), model.coriolis_expr(v, False), model.gravity_expr(False)
        mdot = mass_derivative(model, v)
        skew = (mdot - 2 * coriolis).applyfunc(sp.expand)
        if (skew + skew.T).applyfunc(sp.expand) != sp.zeros(n, n):
            raise ProofError("dM/dt - 2C is not skew-symmetric")
    else:
        # recursive model: C is the Christoffel-symbol matrix by construction (polarisation,
        # recursive.py), for which dM/dt = C + C^T; M, C, G enter as free symbols
        m = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"M{min(i, j)}_{max(i, j)}", real=True))
        coriolis = sp.Matrix(n, n, lambda i, j: sp.Symbol(f"C{i}_{j}", real=True))
        grav = _vec("G", n)
        mdot = coriolis + coriolis.T

    tau_applied = sp.Matrix([(1 - rho[i]) * tau_c[i] / (1 - rho_hat[i]) for i in range(n)])
    m_e2dot = tau_applied + f - coriolis * v - grav - friction - m * alpha1_dot
    f_hat_dot = g.gamma_f.multiply_elementwise(e2)
    rho_hat_dot = sp.Matrix([-g.gamma_rho[i] * tau_c[i] / (1 - rho_hat[i]) * e2[i] for i in range(n)])
    e1_dot = v - qd_d
    vdot = ((e1.multiply_elementwise(g.lam)).T * e1_dot + e2.T * m_e2dot + e2.T * mdot * e2 / 2)[0]
    vdot -= sum((f[i] - f_hat[i]) / g.gamma_f[i] * f_hat_dot[i] for i in range(n))
    vdot -= sum((rho[i] - rho_hat[i]) / g.gamma_rho[i] * rho_hat_dot[i] for i in range(n))

    # V' is linear in the torque: its coefficient must reduce to e2 (loss of effectiveness
    # cancelled by the rho_hat law); then the torque is replaced by the exported law.
    law = backstepping_torque(m, coriolis, grav, friction, f_hat, e1, e2, alpha1, alpha1_dot, g)
    coefficients = [sp.cancel(sp.diff(vdot, tau_c[i])) for i in range(n)]
    for i, c in enumerate(coefficients):
        if sp.expand(c - e2[i]) != 0:
            raise ProofError(f"torque enters V' as {c}, not e2[{i}]")
    rest = vdot.subs({t: 0 for t in tau_c})
    vdot_closed = rest + sum(e2[i] * law[i] for i in range(n))
    claimed = (-sum(g.lam[i] * g.k1[i] * e1[i] ** 2 + g.inertia[i] * g.k2[i] * e2[i] ** 2 for i in range(n))
               - g.kd_mass * (e2.T * m * e2)[0])
    residual = sp.expand(vdot_closed - claimed)
    if residual != 0:
        raise ProofError(f"V' differs from the claimed form by {residual}")
    return {"V": "1/2 e1' Lambda e1 + 1/2 e2' M e2 + 1/2 f~' Gamma_f^-1 f~ + 1/2 rho~' gamma_rho^-1 rho~",
            "Vdot": "-e1' Lambda K1 e1 - e2' (J K2 + kd_mass M) e2",
            "assumptions": "exact model (F_hat = F), constant f and rho, adaptation on, no leakage, "
                           "saturation and projection inactive, gamma_mass = 0 (with gamma_mass > 0, "
                           "V' gains 1/2 f~' d(Gamma_f(q)^-1)/dt f~, zero at rest)",
            "skew_symmetric_Mdot_minus_2C": True,
            **({} if isinstance(model, LagrangeModel) else
               {"model": "M, C, G as symbols with dM/dt = C + C^T (Christoffel C)"})}
