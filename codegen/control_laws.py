"""Backstepping tracking with LuGre friction compensation and actuator-fault adaptation.

Vector form (the paper's Eqs 11-43 written properly, after Slotine & Li 9.2 and
Krstic et al. 1995).  Plant: M q'' + C q' + G + F = (1 - rho) tau + f_a.

    e1 = q - q_d,  alpha1 = q_d' - K1 e1,  e2 = q' - alpha1
    tau_c = M alpha1' + C(q, q') alpha1 + G + F_hat - Lambda e1 - Kd e2 - f_hat
    Kd = J K2 + kd_mass M(q),   Gamma_f = gamma_f + gamma_mass M(q)
    tau   = sat(tau_c / (1 - rho_hat))
    f_hat'   = Gamma_f e2                  (additive fault, from V + 1/2 f~' Gamma_f^-1 f~)
    rho_hat' = -gamma_rho tau e2           (loss of effectiveness, from V + 1/2 rho~' gamma_rho^-1 rho~)
    V = 1/2 e1' Lambda e1 + 1/2 e2' M e2  ->  V' = -e1' Lambda K1 e1 - e2' Kd e2

K2 is a bandwidth (1/s); J (kg m^2 per joint) turns it into torque units, so the wrist,
with ~1/50 of the shoulder's inertia, gets a proportionally smaller torque gain and the
same pole.  That holds where M(q) = diag(J).  kd_mass and gamma_mass (one each per robot,
1/s and 1/s^3) carry the part of the gains that follows M(q) itself, coupling included: an
arm with a configuration much lighter than J, or a light coupled mode (the Panda's joints 1
and 3 near collinear: 0.03 kg m^2 against J of 1.6 and 0.8), is unstable at 1 kHz under
constant gains, and ftc_core.design.gains_for_bandwidth moves there the part of K2 and
gamma_f / J that all joints share, or all of it (the first of its designs stable at every
configuration it samples).  Both are 0 (the constant law) where the constant gains are
stable.  Kd is symmetric positive definite when every k2 > 0 or kd_mass > 0.
No element of M^-1 is needed (the paper's Eqs 31-32 need one and get it wrong).
lyapunov.py proves V' for this exact law at generation time.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import sympy as sp

from . import c_init
from .friction import joint_states, naming, state_count
from .exp_polynomial import polynomial_exp
from .dynamics import RigidBodyModel, mass_symbols, trig_assignments
from .program import Program

class Param(NamedTuple):
    """One parameter's declaration: its name, unit and meaning, its default (None: required;
    the gains' come from ftc_core.design), and the bounds the Lyapunov proof, the projections
    and the tick assume ({"gt" | "ge" | "lt" | "le": value}; none: any finite value).  The
    manifest's layouts carry all of it, and ftc_core builds its parameter classes from them."""
    name: str
    unit: str
    doc: str
    default: object = None
    bounds: dict | None = None


POSITIVE, NONNEGATIVE = {"gt": 0}, {"ge": 0}

# One value per joint, in this order, then the flags.
JOINT_PARAMS = [
    Param("k1", "1/s", "position-error bandwidth K1", bounds=POSITIVE),
    Param("k2", "1/s", "velocity-error bandwidth K2 (its part at the constant inertia J)", bounds=NONNEGATIVE),
    Param("inertia", "kg m^2", "J: scales K2 into torque units, Kd = J K2 + kd_mass M(q)", bounds=POSITIVE),
    Param("lam", "N m/rad", "Lambda: weight of e1 in V and the -Lambda e1 term", bounds=NONNEGATIVE),
    Param("gamma_f", "N m/rad", "additive-fault adaptation gain: f_hat' = gamma_f e2", bounds=NONNEGATIVE),
    Param("leak_f", "1/s", "leakage of f_hat (0: none), keeps it bounded under noise", bounds=NONNEGATIVE),
    Param("f_max", "N m", "projection bound |f_hat| <= f_max", bounds=NONNEGATIVE),
    Param("gamma_rho", "1/(N m rad)", "loss-of-effectiveness gain: rho_hat' = -gamma_rho tau e2", bounds=NONNEGATIVE),
    Param("rho_max", "1", "projection bound 0 <= rho_hat <= rho_max < 1", bounds={"ge": 0, "lt": 1}),
    Param("tau_max", "N m", "torque saturation", bounds=POSITIVE),
]
FLAG_PARAMS = [
    Param("friction_comp", "0/1", "friction compensation on (each joint's friction model)", default=True),
    Param("adapt_f", "0/1", "additive-fault adaptation on", default=True),
    Param("adapt_rho", "0/1", "loss-of-effectiveness adaptation on", default=False),
    Param("kd_mass", "1/s", "velocity-error bandwidth on M(q): Kd = J K2 + kd_mass M(q)", default=0.0,
          bounds=NONNEGATIVE),
    Param("gamma_mass", "1/s^3", "adaptation gain on M(q): Gamma_f = gamma_f + gamma_mass M(q)", default=0.0,
          bounds=NONNEGATIVE),
]

# The law's state, (name, unit, initial: codegen/c_init.py): one value per joint, in this order
# (z_hat: one per friction state, FRICTION_ROWS).  It starts with no estimate: friction states
# relaxed, no additive fault, no loss of effectiveness.
STATE = [
    ("z_hat", "rad", 0), ("f_hat", "N m", 0), ("rho_hat", "1", 0),
]
FRICTION_ROWS = ("z_hat",)
# The law's diagnostics, n values each, in the order of ControlTick.diag.
DIAG = ["e1", "e2", "tau_demand", "saturated"]


def state_layout(n: int, nz: int | None = None) -> list[dict]:
    """Offsets and start values of the law's state xc; nz: the friction states' count (n
    when omitted, one per joint as LuGre has)."""
    sizes = {name: n if nz is None else nz for name in FRICTION_ROWS}
    return c_init.layout("codegen/control_laws.py STATE", STATE, n, sizes=sizes)


def state_names() -> str:
    return "[" + ", ".join(name for name, _, _ in STATE) + "]"


def append_layout(layout: list[dict], n: int, joint_params, flag_params) -> list[dict]:
    """Append per-joint (n values, "per": "joint") then scalar ("per": "robot") parameters
    after those already in layout, each with its declared default and bounds."""
    offset = layout[-1]["offset"] + layout[-1]["size"] if layout else 0
    for group, size, per in ((joint_params, n, "joint"), (flag_params, 1, "robot")):
        for param in group:
            entry = {"name": param.name, "offset": offset, "size": size, "per": per, "unit": param.unit,
                     "doc": param.doc}
            if param.default is not None:
                entry["default"] = param.default
            if param.bounds:
                entry["bounds"] = dict(param.bounds)
            layout.append(entry)
            offset += size
    return layout


def param_layout(n: int) -> list[dict]:
    """Offsets of every parameter in the controller's parameter vector."""
    return append_layout([], n, JOINT_PARAMS, FLAG_PARAMS)


def param_count(n: int) -> int:
    return len(JOINT_PARAMS) * n + len(FLAG_PARAMS)


@dataclass
class Gains:
    """Gains as SymPy objects: entries of a parameter vector, or free symbols for proofs."""

    k1: sp.Matrix
    k2: sp.Matrix
    inertia: sp.Matrix
    lam: sp.Matrix
    gamma_f: sp.Matrix
    leak_f: sp.Matrix
    f_max: sp.Matrix
    gamma_rho: sp.Matrix
    rho_max: sp.Matrix
    tau_max: sp.Matrix
    friction_comp: sp.Expr
    adapt_f: sp.Expr
    adapt_rho: sp.Expr
    kd_mass: sp.Expr
    gamma_mass: sp.Expr

    @classmethod
    def from_vector(cls, p: sp.Matrix, n: int) -> "Gains":
        joint_names = {param.name for param in JOINT_PARAMS}
        values = {}
        for entry in param_layout(n):
            block = p[entry["offset"]:entry["offset"] + entry["size"], 0]
            values[entry["name"]] = block if entry["name"] in joint_names else block[0]
        return cls(**values)

    @classmethod
    def symbols(cls, n: int) -> "Gains":
        """Positive symbols for every gain: a proof with these holds for all gains."""
        vec = lambda name: sp.Matrix(sp.symbols(f"{name}_0:{n}", positive=True))
        return cls(**{param.name: vec(param.name) for param in JOINT_PARAMS},
                   **{param.name: sp.Symbol(param.name, positive=True) for param in FLAG_PARAMS})


def tracking_errors(q, v, q_d, qd_d, qdd_d, g: Gains):
    """e1, e2, alpha1, alpha1' (alpha1' uses the velocity v: e1' = v - q_d')."""
    e1 = q - q_d
    alpha1 = qd_d - g.k1.multiply_elementwise(e1)
    alpha1_dot = qdd_d - g.k1.multiply_elementwise(v - qd_d)
    e2 = v - alpha1
    return e1, e2, alpha1, alpha1_dot


def backstepping_torque(m, coriolis, grav, friction_hat, f_hat, e1, e2, alpha1, alpha1_dot, g: Gains):
    """tau_c = M alpha1' + C alpha1 + G + F_hat - Lambda e1 - Kd e2 - f_hat (the form the
    Lyapunov proof checks, with M, C, G matrices)."""
    return (feedback_torque(m * alpha1_dot + coriolis * alpha1 + grav, friction_hat, f_hat, e1, e2, g)
            - g.kd_mass * (m * e2))


def feedback_torque(model_torque, friction_hat, f_hat, e1, e2, g: Gains):
    """backstepping_torque given model_torque = M alpha1' + C(q, v) alpha1 + G, which the
    rigid-body model computes its own way (law_torque), without Kd's part on M(q), which
    the caller subtracts (mass_parts) from this value as it is, so that with kd_mass = 0 the
    torque is bit for bit the constant law's."""
    kd = g.inertia.multiply_elementwise(g.k2)
    return (model_torque + friction_hat
            - g.lam.multiply_elementwise(e1) - kd.multiply_elementwise(e2) - f_hat)


def mass_parts(prog: Program, m, e2, g: Gains) -> tuple[sp.Matrix, sp.Matrix]:
    """(kd_mass M e2, gamma_mass M e2): the gains' parts on M(q), one product M e2."""
    m_e2 = prog.let_matrix(m * e2, "me")
    return g.kd_mass * m_e2, g.gamma_mass * m_e2


def _clamp(x, lo, hi):
    return sp.Min(sp.Max(x, lo), hi)


@dataclass
class ControlTick:
    """What one evaluation of the law leaves in a Program: named SymPy results."""

    tau: sp.Matrix            # saturated command
    xc_next: sp.Matrix        # [z_hat, f_hat, rho_hat] after dt
    diag: sp.Matrix           # [e1, e2, tau_demand, saturated]
    mass: sp.Matrix           # M(q), named: reusable by an observer at the same q
    friction_hat: sp.Matrix   # LuGre model torque at (v, z_hat), before the on/off flag


def control_law(prog: Program, model: RigidBodyModel, q, v, ref, xc, g: Gains, dt, adapt_gate=None,
                rho_gate=None, friction_velocity=None, sin_cos=None) -> ControlTick:
    """The discrete law at (q, v) into `prog`: backstepping torque, saturation, anti-windup,
    adaptation with projection, exact LuGre observer update.  The trig symbols of q are
    assigned here.  adapt_gate, rho_gate: per joint 0/1, 0 holds that joint's f_hat, rho_hat
    (the firmware tick's conditions); None: adapt everywhere.  friction_velocity: the
    velocity the friction model is evaluated at (the tick's: 0 where its reading says the joint
    is at rest); None: v.  sin_cos: the trig of q (dynamics.trig_assignments; the tick's:
    codegen/trig_polynomial.py); None: libm's."""
    n, joints = model.robot.n, model.robot.joints
    q_d, qd_d, qdd_d = ref[:n, 0], ref[n:2 * n, 0], ref[2 * n:, 0]
    z_hat, f_hat, rho_hat = (xc[e["offset"]:e["offset"] + e["size"], 0]
                             for e in state_layout(n, state_count(joints)))
    trig_assignments(prog, model, q, sin_cos=sin_cos)
    m = mass_symbols(prog, model)
    e1, e2, alpha1, alpha1_dot = tracking_errors(q, v, q_d, qd_d, qdd_d, g)
    e1, e2 = prog.let_matrix(e1, "e1"), prog.let_matrix(e2, "e2")
    alpha1, alpha1_dot = prog.let_matrix(alpha1, "al"), prog.let_matrix(alpha1_dot, "ald")
    f_model, z_next = [], []
    name = naming(prog, stribeck="g", rate_coefficient="a", rate="zd", force="fh")
    for i, (joint, zi) in enumerate(zip(joints, joint_states(z_hat, joints))):
        terms = joint.friction.at(v[i] if friction_velocity is None else friction_velocity[i], zi, name,
                                  exp=polynomial_exp)
        f_model.append(terms.force)
        z_next.extend(terms.implicit_update(dt))
    friction_model = sp.Matrix(f_model)
    tau_constant = prog.let_matrix(feedback_torque(
        model.law_torque(prog, m, v, alpha1, alpha1_dot), g.friction_comp * friction_model, f_hat,
        e1, e2, g), "tk")
    damping_mass, adaptation_mass = mass_parts(prog, m, e2, g)
    tau_c = prog.let_matrix(tau_constant - damping_mass, "tc")
    tau_demand = prog.let_matrix(sp.Matrix([tau_c[i] / (1 - rho_hat[i]) for i in range(n)]), "td")
    tau = prog.let_matrix(sp.Matrix([_clamp(tau_demand[i], -g.tau_max[i], g.tau_max[i])
                                     for i in range(n)]), "tau")
    saturated = sp.Matrix([prog.let(sp.Piecewise((1, sp.Abs(tau_demand[i]) > g.tau_max[i]), (0, True)), "sat")
                           for i in range(n)])
    gate = [1] * n if adapt_gate is None else list(adapt_gate)
    gate_rho = [1] * n if rho_gate is None else list(rho_gate)
    free = [(1 - saturated[i]) * gate[i] for i in range(n)]   # anti-windup: adapt only when unsaturated
    rate = prog.let_matrix(sp.Matrix([g.gamma_f[i] * e2[i] - g.leak_f[i] * f_hat[i] for i in range(n)]), "fr")
    f_next = [_clamp(f_hat[i] + dt * g.adapt_f * free[i] * (rate[i] + adaptation_mass[i]),
                     -g.f_max[i], g.f_max[i]) for i in range(n)]
    # the saturated tau equals the demand wherever adaptation runs (free = 1), and stays finite
    # where the demand overflows (0 * inf would be NaN)
    rho_next = [_clamp(rho_hat[i] - dt * g.adapt_rho * free[i] * gate_rho[i] * g.gamma_rho[i] * tau[i] * e2[i],
                       0, g.rho_max[i]) for i in range(n)]
    return ControlTick(tau, sp.Matrix(z_next + f_next + rho_next),
                       sp.Matrix.vstack(e1, e2, tau_demand, saturated), m, friction_model)


def controller_step(model: RigidBodyModel) -> Program:
    n = model.robot.n
    prog = Program("controller_step", "One servo tick of adaptive backstepping with LuGre "
                   "friction compensation, saturation and anti-windup")
    q = prog.input("q", n, "rad", "measured joint positions")
    v = prog.input("qd", n, "rad/s", "joint velocity (measured or estimated)")
    ref = prog.input("ref", 3 * n, "rad, rad/s, rad/s^2", "reference [q_d, qd_d, qdd_d]")
    xc_layout = state_layout(n, state_count(model.robot.joints))
    xc_units = ", ".join(e["unit"] for e in xc_layout)
    xc = prog.input("xc", c_init.size(xc_layout), xc_units, f"controller state {state_names()}")
    p = prog.input("p", param_count(n), "mixed", "parameters (layout in the manifest)")
    dt = prog.input("dt", 1, "s", "servo period")[0]
    out = control_law(prog, model, q, v, ref, xc, Gains.from_vector(p, n), dt)
    prog.output("tau", out.tau, "N m", "saturated joint torque command")
    prog.output("xc_next", out.xc_next, xc_units, "controller state after dt")
    prog.output("diag", out.diag, "rad, rad/s, N m, 0/1", "[e1, e2, unsaturated demand, saturated flag]")
    return prog


def error_dynamics(model: RigidBodyModel, fd: Program) -> Program:
    """Closed-loop error dynamics xi' = h(xi, f) of the exact, frictionless model under the
    law, xi = [e1, e2, f_hat], f an additive fault torque.  Its linearisation at the
    reference (xi = 0, f = 0) has a closed form in M and C, which ftc_core.design.linearize
    builds from the generated mass and Coriolis matrices (a test holds it to this function's
    finite differences); generated here, those Jacobians were an eighth of a 7-DoF arm's C."""
    n = model.robot.n
    prog = Program("error_dynamics", "Closed-loop error dynamics [e1, e2, f_hat]' under "
                   "the backstepping law, exact frictionless model")
    xi = prog.input("xi", 3 * n, "rad, rad/s, N m", "error state [e1, e2, f_hat]")
    fault = prog.input("f", n, "N m", "additive actuator-fault torque")
    ref = prog.input("ref", 3 * n, "rad, rad/s, rad/s^2", "reference [q_d, qd_d, qdd_d]")
    p = prog.input("p", param_count(n), "mixed", "controller parameters")
    g = Gains.from_vector(p, n)
    q_d, qd_d, qdd_d = ref[:n, 0], ref[n:2 * n, 0], ref[2 * n:, 0]
    e1, e2, f_hat = xi[:n, 0], xi[n:2 * n, 0], xi[2 * n:, 0]
    alpha1 = qd_d - g.k1.multiply_elementwise(e1)
    q, v = prog.let_matrix(q_d + e1, "q"), prog.let_matrix(e2 + alpha1, "v")
    _, _, _, alpha1_dot = tracking_errors(q, v, q_d, qd_d, qdd_d, g)
    trig_assignments(prog, model, q)
    m = mass_symbols(prog, model)
    damping_mass, adaptation_mass = mass_parts(prog, m, e2, g)
    tau = prog.let_matrix(feedback_torque(model.law_torque(prog, m, v, alpha1, alpha1_dot),
                                          sp.zeros(n, 1), f_hat, e1, e2, g) - damping_mass, "tc")
    (qdd,) = prog.inline(fd, [q, v, tau + fault, sp.zeros(n, 1), sp.Matrix([0])], "fd")
    f_hat_dot = g.adapt_f * (g.gamma_f.multiply_elementwise(e2) + adaptation_mass
                             - g.leak_f.multiply_elementwise(f_hat))
    prog.output("xi_dot", sp.Matrix.vstack(v - qd_d, qdd - alpha1_dot, f_hat_dot),
                "rad/s, rad/s^2, N m/s", "error-state derivative")
    return prog
