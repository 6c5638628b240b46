"""The firmware entry point <robot>_ftc_tick: one servo tick of sensor and actuator FTC.

Per joint there are two encoders (primary, backup) and one observer per encoder
(codegen/observers.py: the linear extended-state observer by default, the paper's
super-twisting one with super_twisting = 1), run on the model dynamics with the torque just
commanded; d, its injection, is the acceleration the model misses.
The tick runs four stages (docs/sensor_ftc.md draws the decision as a state diagram):
  1. readings: NaN, Inf, or outside [q_min - margin, q_max + margin] and more than range_jump
     from the observer's prediction, is invalid; an invalid reading never reaches the torque
     (its observer coasts on the model);
  2. residuals: R = y - q1 per encoder, D = y_primary - y_backup, and each observer's d against
     the common baseline the two shared before they disagreed;
  3. decision: |D| > thr_disagree is a detection.  An encoder is blamed only by evidence that a
     healthy encoder cannot produce: its |R| exceeds the other's by thr_residual (a reading that
     moved in a way no motion explains) or its |d - baseline| exceeds the other's by
     thr_injection (an acceleration the torque does not explain; model error is common to both
     observers and cancels), both within evidence_window of the detection's start, when the
     baseline is fresh; or, at any time, its |d| exceeds the other's by thr_model, the bound
     of what model error can make a healthy observer inject, while |D| < linear_range (the
     observers' model is shifted to first order from the feedback).  Blamed for `persistence` consecutive ticks (or invalid) -> latched
     failed, and the other encoder feeds back.  A detection that blames neither is `unisolated`:
     the active encoder keeps feeding back (what the loop does without sensor FTC), no encoder
     is latched on it and the adaptive estimates hold; the application reacts (a controlled
     stop, then torque off: docs/sensor_ftc.md).
  4. control and observers: the law of control_laws.py at the feedback; both observers advance
     with one M and one LDL^T shared with the law.
"""
from __future__ import annotations

import sympy as sp

from . import friction as lugre
from . import observers
from . import c_init
from . import control_laws
from .control_laws import Gains, append_layout, control_law, param_layout as controller_layout
from .logic import either, flag, guard, select
from .dynamics import RigidBodyModel, bias, ldl_factor, ldl_substitute
from .program import Program
from .trigpoly import exact

TICK_JOINT_PARAMS = [
    ("obs_l1", "1/s", "observer position gain l1 (super-twisting: lambda, rad^0.5/s)"),
    ("obs_l2", "1/s^2", "observer velocity gain l2 (super-twisting: alpha, rad/s^2)"),
    ("obs_l3", "1/s^3", "observer disturbance gain l3 (0 for the super-twisting observer)"),
    ("thr_residual", "rad", "blame: |R| of an encoder beyond the other's by this much"),
    ("thr_disagree", "rad", "detection: |y_primary - y_backup| beyond this"),
    ("thr_injection", "rad/s^2", "blame: |d - baseline| of an observer beyond the other's by this much"),
    ("thr_model", "rad/s^2", "blame: |d| of an observer beyond the other's by this much (the model's bound)"),
    ("linear_range", "rad", "the model test blames only while |D| is below this (first-order model shift)"),
    ("range_margin", "rad", "readings outside [q_min - margin, q_max + margin] are invalid ..."),
    ("range_jump", "rad", "... unless within this of their observer's prediction (the joint is there)"),
    ("adapt_deadzone", "rad", "rho_hat adapts only while |q_fb - q_d| exceeds this"),
]
TICK_FLAG_PARAMS = [
    ("persistence", "ticks", "consecutive blamed ticks before an encoder is latched failed"),
    ("evidence_window", "ticks", "the injection test blames only this long after a detection begins"),
    ("frozen_ticks", "ticks", "f_hat holds once the feeding reading is unchanged this long"),
    ("baseline_tau", "s", "time constant of the observers' common injection baseline"),
    ("super_twisting", "0/1", "observer: 1 the paper's super-twisting, 0 the linear extended-state"),
    ("sensor_ftc", "0/1", "isolation and switching on (off: the primary always feeds back)"),
]
# The tick's state, (name, unit, initial: codegen/c_init.py): n values each, then the clock.
# At the first tick both observers sit at their encoder's reading with the measured velocity,
# nothing is estimated, detected or failed (tfail -1: never), and the law starts as
# controller_step does (its own STATE, in one piece).
OBSERVER_STATE = [
    ("q1p", "rad", "primary"), ("q2p", "rad/s", "velocity"), ("dp", "rad/s^2", 0),
    ("q1b", "rad", "backup"), ("q2b", "rad/s", "velocity"), ("db", "rad/s^2", 0),
    ("z_other", "rad", 0), ("y_fed", "rad", 0), ("nfrozen", "ticks", 0), ("base", "rad/s^2", 0), ("ndet", "ticks", 0),
]
ISOLATION_STATE = [
    ("cntp", "ticks", 0), ("cntb", "ticks", 0), ("failp", "0/1", 0), ("failb", "0/1", 0), ("active", "0/1", 0),
    ("tfailp", "s", -1), ("tfailb", "s", -1),
]
STATE = OBSERVER_STATE + control_laws.STATE + ISOLATION_STATE
CLOCK = [("time", "s", 0)]
DIAG = ["Rp", "Rb", "etap", "etab", "D", "detected", "active", "failp", "failb", "unisolated", "e1", "e2",
        "tau_demand", "saturated"]
ENCODERS = ("p", "b")


def param_layout(n: int) -> list[dict]:
    """The controller's parameters, then the observer and isolation ones."""
    return append_layout(controller_layout(n), n, TICK_JOINT_PARAMS, TICK_FLAG_PARAMS)


def state_layout(n: int) -> list[dict]:
    """Offsets and start values of the tick's state s."""
    return c_init.layout("codegen/ftc_tick.py STATE", STATE, n, CLOCK)


def _other_friction(prog, fp, v_other, z_other, dt):
    """The LuGre friction at the non-feeding observer's own velocity, with its own bristle
    state (the feeding observer shares the law's), so that each observer's model holds its
    joint by stiction at rest and slides it in motion as the plant does.  Returns (F, z after
    dt); z advances by implicit Euler, (z + dt v) / (1 + dt a), stable with the exact steady
    state and one exp cheaper than the law's exact update."""
    g = prog.let(lugre.stribeck(fp, v_other), "go")
    a = prog.let(lugre.bristle_rate_coefficient(fp, v_other, g), "ao")
    zd = prog.let(v_other - a * z_other, "zdo")
    return (prog.let(lugre.friction_force(fp, v_other, z_other, zd), "fo"),
            (z_other + dt * v_other) / (1 + dt * a))


def _readings(prog, joint, i, y, n, st, par):
    """Stage 1 and the residuals: per encoder its validity, the reading it may use (the
    observer's prediction when invalid) and R.

    A reading is valid when it is finite and inside the joint's range (with a margin), or
    when it is beyond the range but within range_jump of its observer's prediction: an
    encoder that has followed its joint out of the range tells the truth (a joint running
    away behind a stuck reading does this), while an out-of-range fault jumps there.  Such a
    reading is then judged like any other, by the disagreement and the blame tests, which
    report it unisolated when nothing tells the encoders apart; it is not declared failed on
    the range alone."""
    lo, hi = exact(joint.q_min) - par["range_margin"][i], exact(joint.q_max) + par["range_margin"][i]
    enc = {}
    for t, raw in (("p", y[i]), ("b", y[n + i])):
        q1 = st["q1" + t][i]
        # NaN fails every comparison and +-Inf the range or the jump: the checks are the
        # finiteness check
        in_range = flag(raw >= lo) * flag(raw <= hi)
        valid = prog.let(either(in_range, flag(sp.Abs(raw - q1) <= par["range_jump"][i])), "ok")
        e = prog.let(guard(valid, raw - q1, 0), "R")
        enc[t] = {"valid": valid, "y": prog.let(q1 + e, "ys"), "R": e}
    return enc


def _estimates(prog, i, enc, st, par):
    """Each observer's correction and its estimate now.  A suspect encoder's observer is not
    corrected (it coasts on the model), so a faulty reading drags neither it nor the torque;
    with sensor FTC off only an invalid reading is held back."""
    gains = _observer_gains(par, i)
    for t in ENCODERS:
        c = observers.correction(prog, prog.let(enc[t]["R"] * (1 - enc[t]["freeze"]), "ec"), gains)
        q, v = observers.estimate(prog, _observer_state(st, t, i), c, gains, par["dt"])
        enc[t].update(correction=c, q=q, v=v)


def _observer_gains(par, i) -> observers.ObserverGains:
    return observers.ObserverGains(par["obs_l1"][i], par["obs_l2"][i], par["obs_l3"][i], par["super_twisting"])


def _observer_state(st, t: str, i: int) -> observers.ObserverState:
    return observers.ObserverState(st["q1" + t][i], st["q2" + t][i], st["d" + t][i])


def _decide(prog, i, enc, st, par):
    """Stage 3: detection, blame, latching, the active encoder and the feedback."""
    ftc_on = par["sensor_ftc"]
    both_valid = enc["p"]["valid"] * enc["b"]["valid"]
    healthy_pair = (1 - st["failp"][i]) * (1 - st["failb"][i])
    disagree = prog.let(enc["p"]["y"] - enc["b"]["y"], "D")
    # a detection begins at thr_disagree and lasts while |D| > thr_disagree / 2 (no flicker)
    lasting = flag(st["ndet"][i] > sp.Rational(1, 2))
    over = flag(sp.Abs(disagree) > par["thr_disagree"][i] * (1 - lasting / 2))
    detect = prog.let(over * both_valid * healthy_pair, "det")
    ndet = prog.let(detect * (st["ndet"][i] + 1), "nd")
    # the baseline is the observers' common model mismatch when the detection began; the
    # mismatch moves with the motion, so the comparison with it is trusted only for a while
    fresh = flag(ndet <= par["evidence_window"])
    dev = {t: sp.Abs(st["d" + t][i] - st["base"][i]) for t in ENCODERS}
    residual_gap = prog.let(sp.Abs(enc["p"]["R"]) - sp.Abs(enc["b"]["R"]), "rg")
    injection_gap = prog.let(dev["p"] - dev["b"], "ig")
    # the other observer's model is shifted to first order from the feedback: trusted near it
    in_range = flag(sp.Abs(disagree) < par["linear_range"][i])
    model_gap = prog.let(sp.Abs(st["dp"][i]) - sp.Abs(st["db"][i]), "mg")
    blame = {}
    for t, sign in (("p", 1), ("b", -1)):
        fresh_evidence = fresh * either(flag(sign * residual_gap > par["thr_residual"][i]),
                                     flag(sign * injection_gap > par["thr_injection"][i]))
        model_evidence = in_range * flag(sign * model_gap > par["thr_model"][i])
        blame[t] = prog.let(detect * either(fresh_evidence, model_evidence), "b" + t)
    out = {"D": disagree, "detect": detect, "ndet": ndet,
           "unisolated": prog.let(ftc_on * detect * (1 - blame["p"]) * (1 - blame["b"]), "uni")}
    for t in ENCODERS:
        suspect = prog.let(either(1 - enc[t]["valid"], blame[t]), "sus")
        enc[t]["freeze"] = prog.let(select(ftc_on, suspect, 1 - enc[t]["valid"]), "frz")
        cnt = prog.let(suspect * (st["cnt" + t][i] + 1), "cnt")
        failed_before = st["fail" + t][i]
        new = prog.let((1 - failed_before) * flag(cnt >= par["persistence"]) * ftc_on, "new")
        out.update({"cnt" + t: cnt, "new" + t: new, "fail" + t: prog.let(either(failed_before, new), "fail")})
    active = prog.let(either(st["active"][i], out["failp"] * (1 - out["failb"])), "act")
    _estimates(prog, i, enc, st, par)
    # while the active encoder is suspect and the other is not, the other feeds back
    held = select(active, enc["b"]["freeze"], enc["p"]["freeze"])
    spare = select(active, enc["p"]["freeze"], enc["b"]["freeze"])
    use_b = prog.let(select(ftc_on * held * (1 - spare), 1 - active, active), "ub")
    out["use_b"] = use_b
    for key in ("q", "v"):
        out[key + "fb"] = prog.let(select(use_b, enc["b"][key], enc["p"][key]), key + "fb")
    out["active"] = active
    return out


def ftc_tick(model: RigidBodyModel) -> Program:
    n, robot = model.robot.n, model.robot
    prog = Program("ftc_tick", "One servo tick: encoder validation, two observers, residuals, "
                   "isolation and switching, adaptive backstepping")
    y = prog.input("y", 2 * n, "rad", "encoder readings [primary, backup] (NaN/Inf allowed)",
                   nonfinite_ok=True)
    ref = prog.input("ref", 3 * n, "rad, rad/s, rad/s^2", "reference [q_d, qd_d, qdd_d]")
    s = prog.input("s", c_init.size(state_layout(n)), "mixed", "tick state (layout in the manifest)")
    layout = param_layout(n)
    p = prog.input("p", sum(e["size"] for e in layout), "mixed", "parameters (layout in the manifest)")
    dt = prog.input("dt", 1, "s", "servo period")[0]
    g = Gains.from_vector(p, n)
    per_joint = {name for name, _, _ in TICK_JOINT_PARAMS}
    own = per_joint | {name for name, _, _ in TICK_FLAG_PARAMS}
    par = {e["name"]: p[e["offset"]:e["offset"] + e["size"], 0] if e["name"] in per_joint
           else p[e["offset"], 0] for e in layout if e["name"] in own}
    par["dt"] = dt
    st = {e["name"]: s[e["offset"]:e["offset"] + e["size"], 0] for e in state_layout(n)}

    enc, dec = [], []
    for i, joint in enumerate(robot.joints):
        enc.append(_readings(prog, joint, i, y, n, st, par))
        dec.append(_decide(prog, i, enc[-1], st, par))
    column = lambda key: sp.Matrix([d[key] for d in dec])
    active = column("active")

    law_state = [name for name, _, _ in control_laws.STATE]
    xc = sp.Matrix.vstack(*(st[name] for name in law_state))
    # The adaptive estimates hold while a disagreement is unexplained, since the feedback may be
    # wrong.  f_hat also holds once the feeding reading has not changed for frozen_ticks: a
    # reading stuck at rest is off the truth by up to half a count plus its noise, a constant
    # error that would wind f_hat up until the joint breaks away with the stuck reading still in
    # the loop; a reading that moves keeps f_hat adapting, so actuator faults are compensated
    # down to the fault-free error.  rho_hat holds inside the dead zone |q_fb - q_d| <=
    # adapt_deadzone, an error the encoder cannot resolve, where noise would trade it against
    # f_hat (Peterson and Narendra's bounded-error adaptation).
    qfb = column("qfb")
    use_b = column("use_b")
    # the raw reading; an invalid one is not kept (the state stays finite) and resets the count
    fed_valid = [select(use_b[i], enc[i]["b"]["valid"], enc[i]["p"]["valid"]) for i in range(n)]
    y_raw = [guard(use_b[i], y[n + i], y[i]) for i in range(n)]
    y_fed = [prog.let(guard(fed_valid[i], y_raw[i], st["y_fed"][i]), "yf") for i in range(n)]
    nfrozen = [prog.let(fed_valid[i] * sp.Piecewise((st["nfrozen"][i] + 1, sp.Abs(y_fed[i] - st["y_fed"][i]) <= 0),
                                                    (0, True)), "nfz") for i in range(n)]
    inside = [flag(sp.Abs(qfb[i] - ref[i]) <= par["adapt_deadzone"][i]) for i in range(n)]
    frozen = [flag(nfrozen[i] >= par["frozen_ticks"]) for i in range(n)]
    law = control_law(prog, model, qfb, column("vfb"), ref, xc, g, dt,
                      adapt_gate=sp.Matrix([(1 - d["unisolated"]) * (1 - frozen[i]) for i, d in enumerate(dec)]),
                      rho_gate=sp.Matrix([1 - inside[i] for i in range(n)]))

    # Stage 4, the observers' model acceleration: at the feedback for the feeding encoder's
    # observer (M, C, G and F_hat shared with the law); the other observer's adds the gravity
    # change to its own estimate to first order, M^-1 dG/dq (q_fb - q_other), and the change
    # to the LuGre friction at its own velocity with its own bristle state, so that each
    # observer judges its own encoder against the model (for the feeding observer that change
    # is zero, so it is formed once).  The observers take the
    # torque commanded, not the law's estimate of what reaches the joint ((1 - rho_hat) tau +
    # f_hat): an actuator fault then shows in both observers' d alike and cancels in their
    # comparison, while f_hat winding up behind a faulty encoder leaves the healthy
    # encoder's observer untouched.
    factor = ldl_factor(prog, law.mass)
    qfb, vfb = column("qfb"), column("vfb")
    rhs = prog.let_matrix(law.tau - bias(prog, model, vfb) - g.friction_comp * law.friction_hat, "ra")
    acc_fb = ldl_substitute(prog, factor, rhs)
    pick = lambda key, t: sp.Matrix([enc[i][t][key] for i in range(n)])
    other = {key: sp.Matrix([select(use_b[i], enc[i]["p"][key], enc[i]["b"][key]) for i in range(n)])
             for key in ("q", "v")}
    other_friction = [_other_friction(prog, joint.friction, other["v"][i], st["z_other"][i], dt)
                      for i, joint in enumerate(robot.joints)]
    friction_change = sp.Matrix([law.friction_hat[i] - other_friction[i][0] for i in range(n)])
    shift = prog.let_matrix(model.gravity_jacobian_times(prog, qfb - other["q"])
                            + g.friction_comp * friction_change, "dg")
    acc_other = prog.let_matrix(acc_fb + ldl_substitute(prog, factor, shift), "ao")
    acc = {"p": sp.Matrix([select(use_b[i], acc_other[i], acc_fb[i]) for i in range(n)]),
           "b": sp.Matrix([select(use_b[i], acc_fb[i], acc_other[i]) for i in range(n)])}

    nxt = {k: [] for k, _, _ in STATE}
    base_k = dt / par["baseline_tau"]
    for i in range(n):
        e, d = enc[i], dec[i]
        for t in ENCODERS:
            x = observers.advance(_observer_state(st, t, i), acc[t][i], e[t]["correction"], _observer_gains(par, i), dt)
            nxt["q1" + t].append(x.q1)
            nxt["q2" + t].append(x.q2)
            nxt["d" + t].append(x.d)
            nxt["cnt" + t].append(d["cnt" + t])
            nxt["fail" + t].append(d["fail" + t])
            nxt["tfail" + t].append(select(d["new" + t], st["time"][0], st["tfail" + t][i]))
        # the baseline follows the observers' mean while they agree and holds once they disagree
        mean_d = (st["dp"][i] + st["db"][i]) / 2
        nxt["base"].append(st["base"][i] + (1 - d["detect"]) * base_k * (mean_d - st["base"][i]))
        nxt["ndet"].append(d["ndet"])
        nxt["z_other"].append(other_friction[i][1])
        nxt["y_fed"].append(y_fed[i])
        nxt["nfrozen"].append(nfrozen[i])
        nxt["active"].append(d["active"])
    # a failed encoder's observer is re-seeded from the active one: finite, and ready
    for i in range(n):
        act, d = dec[i]["active"], dec[i]
        for key in ("q1", "q2", "d"):
            vp, vb = prog.let(nxt[key + "p"][i], key + "p"), prog.let(nxt[key + "b"][i], key + "b")
            nxt[key + "p"][i] = select(d["failp"] * act, vb, vp)
            nxt[key + "b"][i] = select(d["failb"] * (1 - act), vp, vb)
    for e in control_laws.state_layout(n):
        nxt[e["name"]] = list(law.xc_next[e["offset"]:e["offset"] + e["size"], 0])
    s_next = sp.Matrix([v for k, _, _ in STATE for v in nxt[k]] + [st["time"][0] + dt])
    prog.output("tau", law.tau, "N m", "saturated joint torque command (finite for any reading)")
    prog.output("s_next", s_next, "mixed", "tick state after dt")
    e1, e2, td, sat = (law.diag[k * n:(k + 1) * n, 0] for k in range(4))
    dev = [sp.Matrix([st["d" + t][i] - st["base"][i] for i in range(n)]) for t in ENCODERS]
    prog.output("diag", sp.Matrix.vstack(pick("R", "p"), pick("R", "b"), *dev, column("D"), column("detect"), active,
                                         column("failp"), column("failb"), column("unisolated"),
                                         e1, e2, td, sat),
                "mixed", "[" + ", ".join(DIAG) + "]")
    return prog
