"""The discrete plant step x_{k+1} = step(x_k, tau, dt), x = [q, qd, z].

One servo period is split (Strang) into
  1. half a period of the friction states, exact for the frozen velocity (the friction
     model's update: LuGre's bristles),
  2. a full period of the rigid body with z frozen, by a two-stage second-order rule
     that evaluates the configuration-dependent terms once, at q_m = q + h/2 qd:
         a1 = M(q_m)^-1 (tau - b(q_m, qd) - F(qd, z))         predictor for the mid velocity
         v_m = qd + h/2 a1
         a2 = M(q_m)^-1 (tau - b(q_m, v_m) - F(v_m, z))       the midpoint acceleration
         q+ = q + h v_m,   qd+ = qd + h a2
     (b = C qd + G).  a1 is O(h) from a(q_k, qd_k), so v_m is O(h^2) exact and the step is
     second order like explicit midpoint, with one sin/cos set, one M and one LDL^T
     factorisation instead of two,
  3. the second half period of the bristle states at the new velocity,
repeated `substeps` times.  The bristle equation is the stiff part (rate sigma0 |v|/g up
to ~7000 1/s here): steps 1 and 3 are exact whatever the rate, so explicit RK4 and its
~2.8 rad/s stability limit are avoided.  What remains explicit is the pre-sliding
spring-damper (~200 rad/s on the ED-7220C wrist): omega h = 0.2 at 1 ms.
"""
from __future__ import annotations

import sympy as sp

from . import c_init
from .friction import joint_states, naming, state_count
from .dynamics import RigidBodyModel, bias, friction_torque, ldl_factor, ldl_substitute, mass_symbols, trig_assignments
from .program import Program


def _friction_half_step(prog: Program, model: RigidBodyModel, qd, z, h) -> sp.Matrix:
    """The friction states after h, exact for the frozen velocity (each model's update)."""
    joints = model.robot.joints
    name = naming(prog, stribeck="g", rate_coefficient="a", state="z")
    return sp.Matrix([value for i, (joint, zi) in enumerate(zip(joints, joint_states(z, joints)))
                      for value in joint.friction.at(qd[i], zi, name).update(h)])


def _rigid_body_step(prog: Program, model: RigidBodyModel, q, qd, z, tau, scale, h, half):
    q_mid = prog.let_matrix(q + half * qd, "qm")
    trig_assignments(prog, model, q_mid)
    factor = ldl_factor(prog, mass_symbols(prog, model))

    def acceleration(v):
        rhs = tau - bias(prog, model, v) - scale * friction_torque(prog, model, v, z)
        return ldl_substitute(prog, factor, prog.let_matrix(rhs, "r"))

    v_mid = prog.let_matrix(qd + half * acceleration(qd), "vm")
    return prog.let_matrix(q + h * v_mid, "q"), prog.let_matrix(qd + h * acceleration(v_mid), "v")


def period(prog: Program, model, x, tau, dt, friction, substeps: int) -> sp.Matrix:
    """x after one period: `substeps` Strang sub-steps.  friction scales the friction torque (a
    number, or a diagonal matrix of per-joint factors); model: a rigid-body model, or anything
    with its robot, trig, mass_expr, coriolis_expr and gravity_expr (uncertain_plant.py)."""
    q, qd, z = _blocks(x, model.robot)
    h = prog.let(dt / substeps, "h")
    half = prog.let(h / 2, "h")
    for _ in range(substeps):
        z = _friction_half_step(prog, model, qd, z, half)
        q, qd = _rigid_body_step(prog, model, q, qd, z, tau, friction, h, half)
        z = _friction_half_step(prog, model, qd, z, half)
    return sp.Matrix.vstack(q, qd, z)


def state_layout(robot) -> list[dict]:
    """The plant state x = [q, qd, z]: its entries' names, offsets, sizes and units (z: every
    joint's friction states, joint after joint: codegen/friction.py)."""
    sizes = (("q", robot.n, "rad"), ("qd", robot.n, "rad/s"), ("z", state_count(robot.joints), "rad"))
    out, offset = [], 0
    for name, size, unit in sizes:
        out.append({"name": name, "offset": offset, "size": size, "unit": unit})
        offset += size
    return out


def _blocks(x, robot) -> list:
    return [x[e["offset"]:e["offset"] + e["size"], 0] for e in state_layout(robot)]


def plant_inputs(prog: Program, robot):
    """The inputs every plant step shares, in order: x, tau, dt, friction."""
    n = robot.n
    x = prog.input("x", c_init.size(state_layout(robot)), "rad, rad/s, rad", "state [q, qd, z]")
    tau = prog.input("tau", n, "N m", "joint torque held over the period (zero-order hold)")
    dt = prog.input("dt", 1, "s", "period")[0]
    friction = prog.input("friction", 1, "1", "1 = friction on (each joint's model), 0 = frictionless")[0]
    return x, tau, dt, friction


def plant_step(model: RigidBodyModel, substeps: int) -> Program:
    n = model.robot.n
    prog = Program("plant_step", f"One servo period of the plant: {substeps} Strang sub-step(s) "
                   "of exact bristle half-steps around a second-order rigid-body step")
    x, tau, dt, scale = plant_inputs(prog, model.robot)
    prog.output("x_next", period(prog, model, x, tau, dt, scale, substeps), "rad, rad/s, rad", "state after dt")
    return prog
