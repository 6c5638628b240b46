"""The continuous-time model as Programs: M, C, G, energy, friction, forward dynamics.

    M(q) q'' + C(q, q') q' + G(q) + F(q', z) = tau        (tau includes any fault torque)

Forward dynamics factorises M = L D L^T inside the program (no symbolic inverse):
the factorisation is a few dozen named scalars, and the zero pattern of M (exact,
from the trig polynomials) removes the terms that vanish.
"""
from __future__ import annotations

import sympy as sp

from .friction import joint_states, naming, state_count
from .lagrange import LagrangeModel
from .recursive import RecursiveModel
from .program import Program

RigidBodyModel = LagrangeModel | RecursiveModel   # M, C, G as polynomials or by recursions


def trig_assignments(prog: Program, model: RigidBodyModel, q: sp.Matrix, sin_cos=None) -> None:
    """s_i = sin(q_i), c_i = cos(q_i): the only transcendental calls of the rigid body.
    sin_cos(prog, x, hint) -> (sin x, cos x) replaces libm's (the tick's:
    codegen/trig_polynomial.py); None: sp.sin, sp.cos."""
    trig = model.trig
    for i in range(model.robot.n):
        s, c = (sp.sin(q[i]), sp.cos(q[i])) if sin_cos is None else sin_cos(prog, q[i], f"tr{i}")
        prog.assignments.append((trig.sin_symbols[i], s))
        prog.assignments.append((trig.cos_symbols[i], c))
    model.bind_pose(prog)


def mass_symbols(prog: Program, model: RigidBodyModel) -> sp.Matrix:
    """M(q), named (the trig symbols of q must be assigned)."""
    return model.mass_matrix(prog)


def _joint_inputs(prog: Program, n: int, with_qd: bool = True):
    q = prog.input("q", n, "rad", "joint positions")
    qd = prog.input("qd", n, "rad/s", "joint velocities") if with_qd else None
    return q, qd


def mass_matrix(model: RigidBodyModel) -> Program:
    prog = Program("mass_matrix", "Joint-space inertia M(q), armature included (row-major n x n)")
    q, _ = _joint_inputs(prog, model.robot.n, with_qd=False)
    trig_assignments(prog, model, q)
    prog.output("M", mass_symbols(prog, model), "kg m^2", "mass matrix, symmetric positive definite")
    return prog


def coriolis_matrix(model: RigidBodyModel) -> Program:
    prog = Program("coriolis_matrix", "Coriolis/centrifugal matrix C(q, qd) from Christoffel "
                   "symbols, so that dM/dt - 2C is skew-symmetric")
    q, qd = _joint_inputs(prog, model.robot.n)
    trig_assignments(prog, model, q)
    prog.output("C", model.coriolis_matrix(prog, qd), "kg m^2/s", "Coriolis matrix (row-major n x n)")
    return prog


def gravity(model: RigidBodyModel) -> Program:
    prog = Program("gravity", "Gravity torque G(q) = dP/dq")
    q, _ = _joint_inputs(prog, model.robot.n, with_qd=False)
    trig_assignments(prog, model, q)
    prog.output("G", model.gravity_vector(prog), "N m", "gravity torque")
    return prog


def energy(model: RigidBodyModel) -> Program:
    prog = Program("energy", "Kinetic, potential and bristle energy (for balances and tests)")
    n = model.robot.n
    q, qd = _joint_inputs(prog, n)
    z = friction_state_input(prog, model)
    trig_assignments(prog, model, q)
    kinetic = (qd.T * mass_symbols(prog, model) * qd)[0] / 2
    joints = model.robot.joints
    stored = sum(j.friction.energy(zi) for j, zi in zip(joints, joint_states(z, joints)))
    prog.output("E", sp.Matrix([kinetic, model.potential_energy(prog), stored]), "J",
                "[kinetic, potential, friction states' (LuGre: bristle spring sum 1/2 sigma0 z^2)]")
    return prog


def friction_state_input(prog: Program, model: RigidBodyModel) -> sp.Matrix:
    """The input z: every joint's friction states (codegen/friction.py), joint after joint."""
    return prog.input("z", state_count(model.robot.joints), "rad", "friction states (LuGre: bristle deflections)")


def friction_terms(prog: Program, model: RigidBodyModel, qd: sp.Matrix, z: sp.Matrix):
    """Named z' (every joint's states, joint after joint) and F (per joint)."""
    zdot, force = [], []
    joints = model.robot.joints
    name = naming(prog, stribeck="g", rate="zd", force="f")
    for i, (joint, zi) in enumerate(zip(joints, joint_states(z, joints))):
        terms = joint.friction.at(qd[i], zi, name)
        zdot.extend(terms.rate)
        force.append(terms.force)
    return sp.Matrix(zdot), sp.Matrix(force)


def friction(model: RigidBodyModel) -> Program:
    prog = Program("friction", "Friction per joint: the friction states' rate z' and torque F")
    n = model.robot.n
    qd = prog.input("qd", n, "rad/s", "joint velocities")
    z = friction_state_input(prog, model)
    zdot, force = friction_terms(prog, model, qd, z)
    prog.output("zdot", zdot, "rad/s", "friction state derivative (LuGre: bristle)")
    prog.output("F", force, "N m", "friction torque (opposes motion)")
    return prog


def steady_friction(model: RigidBodyModel) -> Program:
    prog = Program("steady_friction", "Friction per joint once its states sit at their fixed point for "
                   "the velocity (LuGre: sgn(v) g(v) + sigma2 v), for analyses of what the model can see")
    qd = prog.input("qd", model.robot.n, "rad/s", "joint velocities")
    prog.output("F", sp.Matrix([j.friction.steady_force(qd[i]) for i, j in enumerate(model.robot.joints)]),
                "N m", "steady-state friction torque (opposes motion)")
    return prog


def ldl_factor(prog: Program, m: sp.Matrix):
    """M = L D L^T as named scalars; returns (L, 1/diag(D))."""
    n = m.shape[0]
    lower = sp.zeros(n, n)
    diag, inv_d = [None] * n, [None] * n
    for j in range(n):
        diag[j] = prog.let(m[j, j] - sum(lower[j, k] ** 2 * diag[k] for k in range(j)), "d")
        inv_d[j] = prog.let(1 / diag[j], "dinv")
        for i in range(j + 1, n):
            lower[i, j] = prog.let((m[i, j] - sum(lower[i, k] * lower[j, k] * diag[k]
                                                  for k in range(j))) * inv_d[j], "l")
    return lower, inv_d


def ldl_substitute(prog: Program, factor, b: sp.Matrix) -> sp.Matrix:
    """x = M^-1 b from a factorisation of ldl_factor: forward, diagonal, backward."""
    lower, inv_d = factor
    n = len(inv_d)
    y = [None] * n
    for i in range(n):
        y[i] = prog.let(b[i] - sum(lower[i, k] * y[k] for k in range(i)), "y")
    x = [None] * n
    for i in reversed(range(n)):
        x[i] = prog.let(y[i] * inv_d[i] - sum(lower[k, i] * x[k] for k in range(i + 1, n)), "x")
    return sp.Matrix(x)


def bias(prog: Program, model: RigidBodyModel, qd: sp.Matrix) -> sp.Matrix:
    """C(q, qd) qd + G(q), named (the trig symbols of q must be assigned)."""
    return model.bias(prog, qd)


def friction_torque(prog: Program, model: RigidBodyModel, qd: sp.Matrix, z: sp.Matrix) -> sp.Matrix:
    return friction_terms(prog, model, qd, z)[1]


def forward_dynamics(model: RigidBodyModel) -> Program:
    prog = Program("forward_dynamics", "q'' = M^-1 (tau - C qd - G - friction * F) via L D L^T")
    n = model.robot.n
    q, qd = _joint_inputs(prog, n)
    tau = prog.input("tau", n, "N m", "joint torque (command plus any actuator fault)")
    z = friction_state_input(prog, model)
    scale = prog.input("friction", 1, "1", "1 = friction on (each joint's model), 0 = frictionless")[0]
    trig_assignments(prog, model, q)
    factor = ldl_factor(prog, mass_symbols(prog, model))
    rhs = prog.let_matrix(tau - bias(prog, model, qd) - scale * friction_torque(prog, model, qd, z), "r")
    prog.output("qdd", ldl_substitute(prog, factor, rhs), "rad/s^2", "joint accelerations")
    return prog
