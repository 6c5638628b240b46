"""The firmware entry point <robot>_ftc_tick: one servo tick of sensor and actuator FTC.

Per joint there are two encoders (primary, backup) and one observer per encoder
(codegen/observers.py: the linear extended-state observer by default, the paper's
super-twisting one with super_twisting = 1), run on the model dynamics with the torque just
commanded; d, its injection, is the acceleration the model misses.
The tick runs in stages, each a function taking and giving small records (docs/sensor_ftc.md
draws the decision as a state diagram).  Per joint, in codegen/sensor_ftc.py:
  1. validate: NaN, Inf, or outside [q_min - margin, q_max + margin] and more than range_jump
     from the observer's prediction, is invalid; an invalid reading never reaches the torque
     (its observer coasts on the model);
  2. form_residuals: R = y - q1 per encoder, D = y_primary - y_backup, and each observer's d
     against the common baseline the two shared before they disagreed;
  3. isolate: |D| > thr_disagree is a detection.  An encoder is blamed only by evidence that a
     healthy encoder cannot produce: its |R| exceeds the other's by thr_residual (a reading that
     moved in a way no motion explains) or its |d - baseline| exceeds the other's by
     thr_injection (an acceleration the torque does not explain; model error is common to both
     observers and cancels), both while the detection is young (its age, which falls back only
     while the encoders agree, within evidence_window), when the baseline is fresh; or, at any
     time, its |d| exceeds the other's by thr_model, the bound of what model error can make a
     healthy observer inject: the active encoder (its observer modelled at the feedback,
     exactly) at any disagreement, the other only while |D| < linear_range and the observers'
     velocities differ by less than velocity_range (its model is moved from the feedback's to
     first order in gravity, and takes the feedback's velocity in the Coriolis terms), either
     only until the detection has seen an unknown torque reach both observers (neither |d|
     within thr_model, or both d moved from the baseline alike), unless the blamed reading has
     not changed for frozen_ticks; and only while the other encoder's reading has changed
     within frozen_ticks (a reading that shows no motion cannot tell an actuator fault from a
     fault of the moving one).  Blamed for `persistence` consecutive ticks (or invalid) ->
     latched failed, and the other encoder feeds back.  A detection that blames neither is
     `unisolated`: the active encoder keeps feeding back (what the loop does without sensor
     FTC), no encoder is latched on it and the adaptive estimates hold unless the detection
     has seen an unknown torque (run_law); the application reacts (a controlled stop, then
     torque off: docs/sensor_ftc.md);
  4. observe: each observer's correction (none from a suspect reading) and estimate now;
  5. select_feedback: the active encoder's observer, coasting on the model while its reading
     is held back; the other encoder feeds back only once the active one is latched.
Then for all joints, here:
  6. fed_frozen, run_law: the law of control_laws.py at the feedback, its adaptation held
     where the feedback cannot be trusted;
  7. observer_accelerations, advance: both observers advance with one M and one LDL^T shared
     with the law; the state one period on.
The parameters and state reach the stages as per-joint records (codegen/tick_state.py).
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

import sympy as sp

from .exp_polynomial import polynomial_exp
from .trig_polynomial import sin_cos
from .friction import naming, state_count, state_offsets
from . import observers
from . import c_init
from . import control_laws
from .control_laws import Gains, append_layout, control_law, param_layout as controller_layout
from .logic import either, flag, select
from .dynamics import RigidBodyModel, bias, ldl_factor, ldl_substitute
from .observers import ObserverState
from .program import Program
from .sensor_ftc import JointSensing, sense
from .tick_state import (FRICTION_FIELDS, TICK_FLAG_PARAMS, TICK_JOINT_PARAMS, EncoderMemory, JointMemory,
                         JointParams, Pair, joint_memory, joint_params, law_state, pack_state, per_encoder)

# The tick's state, (name, unit, initial: codegen/c_init.py): n values each (z_other: one per
# friction state, FRICTION_ROWS).  It keeps no clock: the application counts its own ticks, and
# it sees a latch as failp/failb rising (a float32 clock summing dt is 2 % off after an hour,
# and stops at 9.1 h).
# At the first tick both observers sit at their encoder's reading with the measured velocity,
# nothing is estimated, detected or failed, and the law starts as controller_step does (its own
# STATE, in one piece).
OBSERVER_STATE = [
    ("q1p", "rad", "primary"), ("q2p", "rad/s", "velocity"), ("dp", "rad/s^2", 0),
    ("q1b", "rad", "backup"), ("q2b", "rad/s", "velocity"), ("db", "rad/s^2", 0),
    ("z_other", "rad", 0), ("ylp", "rad", 0), ("ylb", "rad", 0), ("nfp", "ticks", 0), ("nfb", "ticks", 0),
    ("base", "rad/s^2", 0), ("ndet", "ticks", 0), ("tqs", "0/1", 0),
]
ISOLATION_STATE = [
    ("cntp", "ticks", 0), ("cntb", "ticks", 0), ("failp", "0/1", 0), ("failb", "0/1", 0), ("active", "0/1", 0),
]
STATE = OBSERVER_STATE + control_laws.STATE + ISOLATION_STATE
FRICTION_ROWS = FRICTION_FIELDS + control_laws.FRICTION_ROWS
DIAG = ["Rp", "Rb", "etap", "etab", "D", "detected", "active", "failp", "failb", "unisolated"] + control_laws.DIAG


def param_layout(n: int) -> list[dict]:
    """The controller's parameters, then the observer and isolation ones."""
    return append_layout(controller_layout(n), n, TICK_JOINT_PARAMS, TICK_FLAG_PARAMS)


def state_layout(n: int, nz: int | None = None) -> list[dict]:
    """Offsets and start values of the tick's state s; nz: the friction states' count (n when
    omitted, one per joint as LuGre has)."""
    sizes = {name: n if nz is None else nz for name in FRICTION_ROWS}
    return c_init.layout("codegen/ftc_tick.py STATE", STATE, n, sizes=sizes)


@dataclass(frozen=True)
class TickInputs:
    """The tick's inputs as the Program's symbols."""
    y: sp.Matrix          # 2 n readings, [primary, backup]
    ref: sp.Matrix        # 3 n, [q_d, qd_d, qdd_d]
    s: sp.Matrix          # the tick state (state_layout)
    p: sp.Matrix          # the parameters (param_layout)
    dt: sp.Expr           # the servo period


@dataclass(frozen=True)
class ObserverModel:
    """Each observer's model acceleration, and the non-feeding observer's friction states after dt."""
    accelerations: list[Pair]   # per joint, per encoder
    z_other_next: list[tuple]   # per joint


def ftc_tick(model: RigidBodyModel) -> Program:
    """The tick as a Program: the sensor FTC of each joint (codegen/sensor_ftc.py), the law at
    its feedback, the observers' model acceleration, and the state one period on."""
    n, joints = model.robot.n, model.robot.joints
    nz = state_count(joints)
    prog = Program("ftc_tick", "One servo tick: encoder validation, two observers, residuals, "
                   "isolation and switching, adaptive backstepping")
    inputs = _declare_inputs(prog, n, nz)
    layout, states = param_layout(n), state_layout(n, nz)
    params = [_band_while_moving(joint_params(inputs.p, layout, i, n, inputs.dt), inputs.ref[n + i]) for i in range(n)]
    memories = [joint_memory(inputs.s, states, i, slots) for i, slots in enumerate(_friction_slots(joints))]
    sensing = [sense(prog, joint, Pair(inputs.y[i], inputs.y[n + i]), memories[i], params[i])
               for i, joint in enumerate(model.robot.joints)]
    gains = Gains.from_vector(inputs.p, n)
    law = run_law(prog, model, inputs, states, sensing, fed_frozen(sensing), params, gains)
    observer_model = observer_accelerations(prog, model, law, sensing, memories, gains, inputs.dt)
    after = [advance(prog, memories[i], sensing[i], observer_model.accelerations[i],
                     observer_model.z_other_next[i], params[i]) for i in range(n)]
    prog.output("tau", law.tau, "N m", "saturated joint torque command (finite for any reading)")
    prog.output("s_next", pack_state(states, after, law.xc_next, control_laws.state_layout(n, nz)),
                "mixed", "tick state after dt")
    prog.output("diag", _diagnostics(law, sensing, memories, n), "mixed", "[" + ", ".join(DIAG) + "]")
    return prog


def _band_while_moving(params: JointParams, qd_d) -> JointParams:
    """The observers' dead band opens only while the joint's reference moves: held still, the
    plain observer pins the estimate to the reading, so the law holds the joint in stiction as
    it did without the band; inside the band the estimate would float and the law dither the
    joint, which a reading stuck at that moment turns into a runaway."""
    return replace(params, obs_deadband=params.obs_deadband * flag(sp.Abs(qd_d) > 0))


def _friction_slots(joints) -> list[tuple[int, int]]:
    """Per joint, its friction states' (first index, count) in a friction row."""
    return [(offset, joint.friction.states) for offset, joint in zip(state_offsets(joints), joints)]


def _declare_inputs(prog: Program, n: int, nz: int) -> TickInputs:
    y = prog.input("y", 2 * n, "rad", "encoder readings [primary, backup] (NaN/Inf allowed)",
                   nonfinite_ok=True)
    ref = prog.input("ref", 3 * n, "rad, rad/s, rad/s^2", "reference [q_d, qd_d, qdd_d]")
    s = prog.input("s", c_init.size(state_layout(n, nz)), "mixed", "tick state (layout in the manifest)")
    p = prog.input("p", sum(e["size"] for e in param_layout(n)), "mixed", "parameters (layout in the manifest)")
    return TickInputs(y, ref, s, p, prog.input("dt", 1, "s", "servo period")[0])


def fed_frozen(sensing: list[JointSensing]) -> list[sp.Expr]:
    """Per joint, 0/1: the reading that feeds back has not changed for frozen_ticks."""
    return [select(joint.feedback.use_b, joint.readings.backup.frozen, joint.readings.primary.frozen)
            for joint in sensing]


def run_law(prog: Program, model: RigidBodyModel, inputs: TickInputs, states: list[dict], sensing: list[JointSensing],
            frozen: list[sp.Expr], params: list[JointParams], gains: Gains) -> control_laws.ControlTick:
    """The law of control_laws.py at the feedback; gives its torque, state after dt and M.

    The adaptive estimates hold while a disagreement is unexplained, since the feedback may be
    wrong, unless the detection has seen an unknown torque reach both observers (the memory of
    form_residuals: both |d| beyond thr_model, or both d moved from the baseline alike): an
    actuator fault then reaches the joint whichever encoder is faulty, and they adapt to it as
    they do without sensor FTC (bench/combined_faults.py: a backup fault, then an actuator fault
    on its joint, left 27 of 300 runs above twice the loop without sensor FTC's error while they
    held; 8 with the gate on both |d| beyond thr_model alone, 5 on the memory).  f_hat also holds
    once the feeding reading has not changed for frozen_ticks: a reading stuck at rest is off
    the truth by up to half a count plus its noise, a constant error that would wind f_hat up
    until the joint breaks away with the stuck reading still in the loop; a reading that moves
    keeps f_hat adapting, so actuator faults are compensated down to the fault-free error.  While
    the feeding reading is unchanged so long, the friction model also takes the joint at rest
    (velocity 0: the bristles hold their deflection): the reading says it moved less than a
    count in frozen_ticks, and the friction at the observer's small velocity estimate only
    pushed a joint whose reading had stuck, the way the stuck reading never shows (an elbow
    stuck at rest slid away at 0.015 rad/s, 7 rad in 8 s).
    rho_hat holds inside the dead zone |q_fb - q_d| <= adapt_deadzone, an error the encoder
    cannot resolve, where noise would trade it against f_hat (Peterson and Narendra's
    bounded-error adaptation)."""
    n = len(sensing)
    q_fb = sp.Matrix([joint.feedback.q for joint in sensing])
    inside = [flag(sp.Abs(q_fb[i] - inputs.ref[i]) <= params[i].adapt_deadzone) for i in range(n)]
    adapt_gate = sp.Matrix([either(1 - joint.isolation.unisolated, joint.residuals.torque_seen) * (1 - frozen[i])
                            for i, joint in enumerate(sensing)])
    v_fb = sp.Matrix([joint.feedback.v for joint in sensing])
    # bound once: inline, SymPy rewrites |v (1 - frozen)| and the like at every use (+30 ops)
    at_rest = prog.let_matrix(sp.Matrix([v_fb[i] * (1 - frozen[i]) for i in range(n)]), "vf")
    return control_law(prog, model, q_fb, v_fb, inputs.ref,
                       law_state(inputs.s, states, control_laws.state_layout(n, state_count(model.robot.joints))),
                       gains, inputs.dt, adapt_gate=adapt_gate,
                       rho_gate=sp.Matrix([1 - inside[i] for i in range(n)]), friction_velocity=at_rest,
                       sin_cos=sin_cos)


def observer_accelerations(prog: Program, model: RigidBodyModel, law: control_laws.ControlTick,
                           sensing: list[JointSensing], memories: list[JointMemory], gains: Gains,
                           dt) -> ObserverModel:
    """Each observer's model acceleration: at the feedback for the feeding encoder's
    observer (M, C, G and F_hat shared with the law, one LDL^T); the other observer's adds the
    gravity change to its own estimate to first order, M^-1 dG/dq (q_fb - q_other), and the
    change to the friction at its own velocity with its own friction states, so that each
    observer judges its own encoder against the model (for the feeding observer that change
    is zero, so it is formed once).  The observers take the torque commanded, not the law's
    estimate of what reaches the joint ((1 - rho_hat) tau + f_hat): an actuator fault then
    shows in both observers' d alike and cancels in their comparison, while f_hat winding up
    behind a faulty encoder leaves the healthy encoder's observer untouched."""
    use_b = [joint.feedback.use_b for joint in sensing]
    q_fb = sp.Matrix([joint.feedback.q for joint in sensing])
    v_fb = sp.Matrix([joint.feedback.v for joint in sensing])
    factor = ldl_factor(prog, law.mass)
    rhs = prog.let_matrix(law.tau - bias(prog, model, v_fb) - gains.friction_comp * law.friction_hat, "ra")
    acc_fb = ldl_substitute(prog, factor, rhs)
    # the observer that does not feed back: the primary's when the backup does
    q_other = sp.Matrix([select(use_b[i], joint.estimates.primary.q, joint.estimates.backup.q)
                         for i, joint in enumerate(sensing)])
    v_other = sp.Matrix([select(use_b[i], joint.estimates.primary.v, joint.estimates.backup.v)
                         for i, joint in enumerate(sensing)])
    other_friction = [_other_friction(prog, joint.friction, v_other[i], memories[i].z_other, dt)
                      for i, joint in enumerate(model.robot.joints)]
    friction_change = sp.Matrix([law.friction_hat[i] - force for i, (force, _) in enumerate(other_friction)])
    shift = prog.let_matrix(model.gravity_jacobian_times(prog, q_fb - q_other)
                            + gains.friction_comp * friction_change, "dg")
    acc_other = prog.let_matrix(acc_fb + ldl_substitute(prog, factor, shift), "ao")
    accelerations = [Pair(select(use_b[i], acc_other[i], acc_fb[i]), select(use_b[i], acc_fb[i], acc_other[i]))
                     for i in range(len(sensing))]
    return ObserverModel(accelerations, [z_next for _, z_next in other_friction])


def _other_friction(prog, friction, v_other, z_other, dt):
    """The friction at the non-feeding observer's own velocity, with its own friction states
    (the feeding observer shares the law's), so that each observer's model holds its joint by
    stiction at rest and slides it in motion as the plant does.  Returns (F, z after dt); z
    advances by the model's implicit update, as the law's does (stable, with the exact steady
    state)."""
    terms = friction.at(v_other, z_other, naming(prog, stribeck="go", rate_coefficient="ao", rate="zdo", force="fo"),
                        exp=polynomial_exp)
    return terms.force, terms.implicit_update(dt)


def advance(prog: Program, memory: JointMemory, sensing: JointSensing, accelerations: Pair,
            z_other_next, params: JointParams) -> JointMemory:
    """One joint's state after dt (but the law's own): both observers advanced on their model
    acceleration (a failed encoder's observer re-seeded from the active one: finite, and
    ready), the latches and counts of isolation, and
    the baseline, which follows the observers' mean while they agree and holds once they
    disagree."""
    gains, isolation = params.observer_gains, sensing.isolation
    advanced = per_encoder(lambda encoder, estimate, acceleration: observers.advance(
        encoder.observer, acceleration, estimate.correction, gains, params.dt),
        memory.encoders, sensing.estimates, accelerations)
    observer_next = _reseed(prog, advanced, isolation)
    encoders = per_encoder(lambda encoder, verdict, observer, reading: EncoderMemory(
        observer, verdict.count, verdict.failed, reading.last, reading.ticks_unchanged),
        memory.encoders, isolation.verdicts, observer_next, sensing.readings)
    primary, backup = memory.encoders
    mean_d = (primary.observer.d + backup.observer.d) / 2
    baseline = memory.baseline + (1 - sensing.residuals.detected) * (params.dt / params.baseline_tau) * (
        mean_d - memory.baseline)
    return JointMemory(encoders, z_other_next, baseline, sensing.residuals.detection_age, isolation.active,
                       sensing.residuals.torque_seen)


def _reseed(prog: Program, advanced: Pair[ObserverState], isolation) -> Pair[ObserverState]:
    """The observers after dt, a failed encoder's re-seeded from the active one's."""
    active, verdicts = isolation.active, isolation.verdicts
    primary, backup = {}, {}
    for field in fields(ObserverState):
        value_p = prog.let(getattr(advanced.primary, field.name), field.name + "p")
        value_b = prog.let(getattr(advanced.backup, field.name), field.name + "b")
        primary[field.name] = select(verdicts.primary.failed * active, value_b, value_p)
        backup[field.name] = select(verdicts.backup.failed * (1 - active), value_p, value_b)
    return Pair(ObserverState(**primary), ObserverState(**backup))


def _diagnostics(law: control_laws.ControlTick, sensing: list[JointSensing], memories: list[JointMemory],
                 n: int) -> sp.Matrix:
    """The diag output, in DIAG's order."""
    e1, e2, tau_demand, saturated = (law.diag[k * n:(k + 1) * n, 0] for k in range(4))
    column = lambda value: sp.Matrix([value(joint) for joint in sensing])
    # each observer's injection against the baseline, at the tick's start
    eta_p = sp.Matrix([memory.encoders.primary.observer.d - memory.baseline for memory in memories])
    eta_b = sp.Matrix([memory.encoders.backup.observer.d - memory.baseline for memory in memories])
    return sp.Matrix.vstack(column(lambda joint: joint.readings.primary.residual),
                            column(lambda joint: joint.readings.backup.residual), eta_p, eta_b,
                            column(lambda joint: joint.residuals.disagreement),
                            column(lambda joint: joint.residuals.detected),
                            column(lambda joint: joint.isolation.active),
                            column(lambda joint: joint.isolation.verdicts.primary.failed),
                            column(lambda joint: joint.isolation.verdicts.backup.failed),
                            column(lambda joint: joint.isolation.unisolated),
                            e1, e2, tau_demand, saturated)
