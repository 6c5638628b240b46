"""The discrete plant step x_{k+1} = step(x_k, tau, dt), x = [q, qd, z].

One servo period is split (Strang) into
  1. half a period of the bristle states, exact for the frozen velocity (friction.bristle_update),
  2. a full period of the rigid body, explicit midpoint (RK2) on (q, qd) with z frozen,
  3. the second half period of the bristle states at the new velocity,
repeated `substeps` times.  The bristle equation is the stiff part (rate sigma0 |v|/g up
to ~3000 1/s here): stage 1 and 3 are exact whatever the rate, so explicit RK4 and its
~2.8 rad/s stability limit are avoided.  What remains explicit is the pre-sliding
spring-damper (~200 rad/s on the ED-7220C wrist): omega h = 0.2 at 1 ms, inside the
midpoint rule's damped stability region.  Two forward-dynamics evaluations per sub-step.
"""
from __future__ import annotations

import sympy as sp

from . import friction as lugre
from .lagrange import LagrangeModel
from .program import Program


def _bristle_half_step(prog: Program, model: LagrangeModel, qd, z, h) -> sp.Matrix:
    out = []
    for i, joint in enumerate(model.robot.joints):
        p = joint.friction
        g = prog.let(lugre.stribeck(p, qd[i]), "g")
        a = prog.let(lugre.bristle_rate_coefficient(p, qd[i], g), "a")
        out.append(prog.let(lugre.bristle_update(a, qd[i], z[i], h), "z"))
    return sp.Matrix(out)


def plant_step(model: LagrangeModel, fd: Program, substeps: int) -> Program:
    n = model.robot.n
    prog = Program("plant_step", f"One servo period of the plant: {substeps} Strang sub-step(s) "
                   "of exact bristle half-steps around an explicit-midpoint rigid-body step")
    x = prog.input("x", 3 * n, "rad, rad/s, rad", "state [q, qd, z]")
    tau = prog.input("tau", n, "N m", "joint torque held over the period (zero-order hold)")
    dt = prog.input("dt", 1, "s", "period")[0]
    scale = prog.input("friction", 1, "1", "1 = LuGre friction on, 0 = frictionless")[0]
    q, qd, z = x[:n, 0], x[n:2 * n, 0], x[2 * n:, 0]
    h = prog.let(dt / substeps, "h")
    half = prog.let(h / 2, "h")
    for _ in range(substeps):
        z = _bristle_half_step(prog, model, qd, z, half)
        (acc,) = prog.inline(fd, [q, qd, tau, z, sp.Matrix([scale])], "k")
        q_mid = prog.let_matrix(q + half * qd, "qm")
        qd_mid = prog.let_matrix(qd + half * acc, "vm")
        (acc_mid,) = prog.inline(fd, [q_mid, qd_mid, tau, z, sp.Matrix([scale])], "k")
        q = prog.let_matrix(q + h * qd_mid, "q")
        qd = prog.let_matrix(qd + h * acc_mid, "v")
        z = _bristle_half_step(prog, model, qd, z, half)
    prog.output("x_next", sp.Matrix.vstack(q, qd, z), "rad, rad/s, rad", "state after dt")
    return prog
