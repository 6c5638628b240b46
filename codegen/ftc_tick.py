"""The firmware entry point <robot>_ftc_tick: one servo tick of sensor and actuator FTC.

Per joint there are two encoders (primary, backup) and one super-twisting observer (STO,
Davila, Fridman & Levant 2005; paper Eqs 44-45) per encoder, on the model dynamics:
    e = y - q1_hat,  q1_hat' = q2_hat + lambda |e|^1/2 sgn e,  q2_hat' = a_model + alpha sgn e
Residuals and decision, every tick:
  - validity: NaN, Inf or outside [q_min - margin, q_max + margin] -> invalid; the reading
    is replaced by the observer's prediction, so it never reaches the torque;
  - R = y - q1_hat per encoder (paper Eq 49, threshold thr_residual): jumps;
  - eta = low-pass of alpha sgn e, the equivalent output injection: the model mismatch the
    observer must inject, in rad/s^2.  An observer driven by a drifting or stuck encoder
    follows it, so R returns toward zero, but the motion it then implies disagrees with the
    torque through gravity and friction, and eta shows it;
  - D = y_primary - y_backup (threshold thr_disagree): with two encoders and the model as
    voters, the encoder with the larger score |R|/thr_residual + |eta|/thr_injection is
    blamed; a suspect encoder's observer coasts on the model (no correction).
  - an encoder suspect for `persistence` consecutive ticks is latched as failed (time
    recorded); the feedback switches to the backup in the same tick if the primary failed.
The feedback is the active encoder's reading (its observer's prediction while suspect) and
its observer's velocity; the backup's observer has tracked the backup all along, so the
switch needs no re-seeding and causes no torque jump.  Then the control law of
control_laws.py runs at that feedback, and both observers are advanced with the torque
just commanded (one M, one LDL^T, shared with the law).
"""
from __future__ import annotations

import sympy as sp

from . import friction as lugre
from .control_laws import Gains, append_layout, control_law, param_layout as controller_layout
from .dynamics import RigidBodyModel, bias, ldl_factor, ldl_substitute
from .program import Program
from .trigpoly import exact

TICK_JOINT_PARAMS = [
    ("sto_lambda", "rad^0.5/s", "STO position gain lambda"),
    ("sto_alpha", "rad/s^2", "STO velocity gain alpha (> the unknown-input bound f+)"),
    ("thr_residual", "rad", "threshold on |R| = |y - q1_hat| per encoder"),
    ("thr_disagree", "rad", "threshold on |y_primary - y_backup|"),
    ("thr_injection", "rad/s^2", "scale of the injection residual in the isolation score"),
    ("range_margin", "rad", "readings outside [q_min - margin, q_max + margin] are invalid"),
]
TICK_FLAG_PARAMS = [
    ("persistence", "ticks", "consecutive suspect ticks before an encoder is declared failed"),
    ("injection_tau", "s", "time constant of the injection-residual filter"),
    ("evidence_margin", "1", "mean score difference needed to name the faulty encoder"),
    ("sensor_ftc", "0/1", "isolation and switching on (off: the primary always feeds back)"),
]
STATE = [  # (name, unit): n values each, then the clock
    ("q1p", "rad"), ("q2p", "rad/s"), ("q1b", "rad"), ("q2b", "rad/s"),
    ("etap", "rad/s^2"), ("etab", "rad/s^2"),
    ("z_hat", "rad"), ("f_hat", "N m"), ("rho_hat", "1"),
    ("cntp", "ticks"), ("cntb", "ticks"), ("failp", "0/1"), ("failb", "0/1"), ("active", "0/1"),
    ("tfailp", "s"), ("tfailb", "s"), ("evid", "s"), ("watch", "s"),
]
DIAG = ["Rp", "Rb", "etap", "etab", "D", "active", "failp", "failb", "unisolated", "e1", "e2",
        "tau_demand", "saturated"]


def param_layout(n: int) -> list[dict]:
    """The controller's parameters, then the observer and isolation ones."""
    return append_layout(controller_layout(n), n, TICK_JOINT_PARAMS, TICK_FLAG_PARAMS)


def state_layout(n: int) -> list[dict]:
    out = [{"name": name, "offset": i * n, "size": n, "unit": unit} for i, (name, unit) in enumerate(STATE)]
    out.append({"name": "time", "offset": len(STATE) * n, "size": 1, "unit": "s"})
    return out


def _flag(cond) -> sp.Expr:
    return sp.Piecewise((1, cond), (0, True))


def _guard(c, a, b) -> sp.Expr:
    """c ? a : b as a real branch: a NaN in the branch not taken never propagates."""
    return sp.Piecewise((a, c > sp.Rational(1, 2)), (b, True))


def _select(c, a, b) -> sp.Expr:
    """c ? a : b for a 0/1 flag c and finite a, b, as arithmetic: b + c (a - b)."""
    return b + c * (a - b)


def _or(*flags) -> sp.Expr:
    out = sp.Integer(1)
    for f in flags:
        out *= 1 - f
    return 1 - out


def ftc_tick(model: RigidBodyModel) -> Program:
    n, robot = model.robot.n, model.robot
    prog = Program("ftc_tick", "One servo tick: encoder validation, two super-twisting observers, "
                   "residuals, isolation and switching, adaptive backstepping")
    y = prog.input("y", 2 * n, "rad", "encoder readings [primary, backup] (NaN/Inf allowed)",
                   nonfinite_ok=True)
    ref = prog.input("ref", 3 * n, "rad, rad/s, rad/s^2", "reference [q_d, qd_d, qdd_d]")
    s = prog.input("s", len(STATE) * n + 1, "mixed", "tick state (layout in the manifest)")
    layout = param_layout(n)
    p = prog.input("p", sum(e["size"] for e in layout), "mixed", "parameters (layout in the manifest)")
    dt = prog.input("dt", 1, "s", "servo period")[0]
    g = Gains.from_vector(p, n)
    per_joint = {name for name, _, _ in TICK_JOINT_PARAMS}
    own = per_joint | {name for name, _, _ in TICK_FLAG_PARAMS}
    par = {e["name"]: p[e["offset"]:e["offset"] + e["size"], 0] if e["name"] in per_joint
           else p[e["offset"], 0] for e in layout if e["name"] in own}
    st = {e["name"]: s[e["offset"]:e["offset"] + e["size"], 0] for e in state_layout(n)}
    ftc_on = par["sensor_ftc"]

    cols = {k: [] for k in ("valid_p", "valid_b", "yp", "yb", "Rp", "Rb", "D", "frz_p", "frz_b", "cnt_p",
                            "cnt_b", "fail_p", "fail_b", "new_p", "new_b", "active", "qfb", "vfb",
                            "evid", "watch", "unisolated", "switch")}
    for i, joint in enumerate(robot.joints):
        lo, hi = exact(joint.q_min) - par["range_margin"][i], exact(joint.q_max) + par["range_margin"][i]
        enc = {}
        for tag, raw, q1 in (("p", y[i], st["q1p"][i]), ("b", y[n + i], st["q1b"][i])):
            # NaN fails both comparisons and +-Inf one of them: the range check is the validity check
            valid = prog.let(_flag(raw >= lo) * _flag(raw <= hi), "ok")
            safe = prog.let(_guard(valid, raw, q1), "ys")
            enc[tag] = {"valid": valid, "y": safe, "R": prog.let(safe - q1, "R")}
        eta = {"p": st["etap"][i], "b": st["etab"][i]}
        disagree = prog.let(enc["p"]["y"] - enc["b"]["y"], "D")
        dis = prog.let(_flag(sp.Abs(disagree) > par["thr_disagree"][i]) * enc["p"]["valid"] * enc["b"]["valid"],
                       "dis")
        # score difference primary - backup, |R|/thr_residual + |eta|/thr_injection each
        # (two divisions, not four: a VDIV is 14 cycles on a Cortex-M4F)
        score_diff = ((sp.Abs(enc["p"]["R"]) - sp.Abs(enc["b"]["R"])) / par["thr_residual"][i]
                      + (sp.Abs(eta["p"]) - sp.Abs(eta["b"])) / par["thr_injection"][i])
        # evidence: the mean score difference since the encoders began to disagree
        # (|D| > thr_disagree / 4); at |D| > thr_disagree it names the encoder, or nobody if
        # the mean is within +-evidence_margin (reported as unisolated)
        watching = prog.let(_flag(sp.Abs(disagree) > par["thr_disagree"][i] / 4)
                            * enc["p"]["valid"] * enc["b"]["valid"], "w")
        evidence = prog.let(watching * (st["evid"][i] + dt * score_diff), "ev")
        watched = prog.let(watching * (st["watch"][i] + dt), "wt")
        bar = prog.let(par["evidence_margin"] * sp.Max(watched, dt), "bar")   # mean > margin
        # once one encoder has failed, disagreeing with it says nothing about the other
        healthy_pair = (1 - st["failp"][i]) * (1 - st["failb"][i])
        blame = {"p": prog.let(dis * healthy_pair * _flag(evidence > bar), "bp"),
                 "b": prog.let(dis * healthy_pair * _flag(evidence < -bar), "bb")}
        cols["evid"].append(evidence)
        cols["watch"].append(watched)
        # a disagreement between two healthy encoders that names neither (once one has failed,
        # the disagreement with it is explained and nothing is left unisolated)
        cols["unisolated"].append(dis * healthy_pair * (1 - blame["p"]) * (1 - blame["b"]))
        cnt, fail, new = {}, {}, {}
        for t in ("p", "b"):
            jump = _flag(sp.Abs(enc[t]["R"]) > par["thr_residual"][i])
            suspect = prog.let(_or(1 - enc[t]["valid"], jump, blame[t]), "sus")
            enc[t]["suspect"] = suspect
            # with sensor FTC off only invalid readings are held back (NaN safety); the observer
            # is otherwise the paper's plain STO on the primary
            enc[t]["freeze"] = prog.let(_select(ftc_on, suspect, 1 - enc[t]["valid"]), "frz")
            cnt[t] = prog.let(suspect * (st["cnt" + t][i] + 1), "cnt")
            failed_before = st["fail" + t][i]
            new[t] = prog.let((1 - failed_before) * _flag(cnt[t] >= par["persistence"]) * ftc_on, "new")
            fail[t] = prog.let(_or(failed_before, new[t]), "fail")
        active = prog.let(_or(st["active"][i], fail["p"] * (1 - fail["b"])), "act")
        y_act = _select(active, enc["b"]["y"], enc["p"]["y"])
        q1_act = _select(active, st["q1b"][i], st["q1p"][i])
        hold = prog.let(_select(active, enc["b"]["freeze"], enc["p"]["freeze"]), "hold")
        cols["qfb"].append(prog.let(_select(hold, q1_act, y_act), "qfb"))
        # the velocity of the observer that was active: on the switching tick it carries on,
        # and the new active observer is re-seeded with it (no step in the torque)
        cols["vfb"].append(prog.let(_select(st["active"][i], st["q2b"][i], st["q2p"][i]), "vfb"))
        cols["switch"].append(active - st["active"][i])
        for key, value in (("valid_p", enc["p"]["valid"]), ("valid_b", enc["b"]["valid"]),
                           ("yp", enc["p"]["y"]), ("yb", enc["b"]["y"]), ("Rp", enc["p"]["R"]),
                           ("Rb", enc["b"]["R"]), ("D", disagree), ("frz_p", enc["p"]["freeze"]),
                           ("frz_b", enc["b"]["freeze"]), ("cnt_p", cnt["p"]), ("cnt_b", cnt["b"]),
                           ("fail_p", fail["p"]), ("fail_b", fail["b"]), ("new_p", new["p"]),
                           ("new_b", new["b"]), ("active", active)):
            cols[key].append(value)
    c = {k: sp.Matrix(v) for k, v in cols.items()}

    xc = sp.Matrix.vstack(st["z_hat"], st["f_hat"], st["rho_hat"])
    law = control_law(prog, model, c["qfb"], c["vfb"], ref, xc, g, dt)

    # the observers' model acceleration: at the feedback for the active encoder's observer
    # (M, C, G and F_hat shared with the law); the other observer's adds the gravity change
    # to its own reading to first order, M^-1 dG/dq (q_fb - y_other), so that each observer
    # judges its own encoder against the model
    factor = ldl_factor(prog, law.mass)
    # the torque the joint gets, as the law estimates it: (1 - rho_hat) tau + f_hat; friction
    # modelled exactly when the law compensates it (friction_comp: the tick's friction model)
    applied = sp.Matrix([(1 - st["rho_hat"][i]) * law.tau[i] + st["f_hat"][i] for i in range(n)])
    rhs = prog.let_matrix(applied - bias(prog, model, c["vfb"]) - g.friction_comp * law.friction_hat, "ra")
    acc_act = ldl_substitute(prog, factor, rhs)
    # what the adaptive estimates add to the model, M^-1 (applied - tau): added back into the
    # injection residual, which thus measures the mismatch of the bare model.  f_hat learns any
    # persistent mismatch, a drifting encoder's included; a residual net of it would hide the
    # drift, while an actuator fault, common to both observers, cancels in their difference.
    adapt_acc = ldl_substitute(prog, factor, prog.let_matrix(applied - law.tau, "rf"))
    y_other = sp.Matrix([_select(c["active"][i], c["yp"][i], c["yb"][i]) for i in range(n)])
    v_other = sp.Matrix([_select(c["active"][i], st["q2p"][i], st["q2b"][i]) for i in range(n)])
    f_other = []
    for i, joint in enumerate(robot.joints):
        fp, v = joint.friction, prog.let(v_other[i], "vo")
        gi = law.stribeck[i]     # g at the feedback velocity: close, and no second exp per joint
        zd = v - lugre.bristle_rate_coefficient(fp, v, gi) * st["z_hat"][i]
        f_other.append(lugre.friction_force(fp, v, st["z_hat"][i], zd))
    shift = prog.let_matrix(model.gravity_jacobian_times(prog, c["qfb"] - y_other)
                            + g.friction_comp * (law.friction_hat - sp.Matrix(f_other)), "dg")
    acc_oth = prog.let_matrix(acc_act + ldl_substitute(prog, factor, shift), "ao")

    nxt = {k: [] for k, _ in STATE}
    eta_k = dt / par["injection_tau"]
    for i in range(n):
        for t in ("p", "b"):
            a = _select(c["active"][i], acc_oth[i] if t == "p" else acc_act[i],
                        acc_act[i] if t == "p" else acc_oth[i])
            q1, q2, e = st["q1" + t][i], st["q2" + t][i], c["R" + t][i]
            on = 1 - c["frz_" + t][i]
            sgn = sp.sign(e)
            corr2 = on * par["sto_alpha"][i] * sgn
            nxt["q1" + t].append(q1 + dt * (q2 + on * par["sto_lambda"][i] * sp.sqrt(sp.Abs(e)) * sgn))
            nxt["q2" + t].append(q2 + dt * (a + corr2))
            nxt["eta" + t].append(st["eta" + t][i] + eta_k * (corr2 + on * adapt_acc[i] - st["eta" + t][i]))
            nxt["cnt" + t].append(c["cnt_" + t][i])
            nxt["fail" + t].append(c["fail_" + t][i])
            nxt["tfail" + t].append(_select(c["new_" + t][i], st["time"][0], st["tfail" + t][i]))
        nxt["active"].append(c["active"][i])
        nxt["evid"].append(c["evid"][i])
        nxt["watch"].append(c["watch"][i])
    # a failed encoder's observer is re-seeded from the active one: finite, and ready
    for i in range(n):
        q1p, q2p, q1b, q2b = (prog.let(nxt[k][i], k) for k in ("q1p", "q2p", "q1b", "q2b"))
        act = c["active"][i]
        nxt["q1p"][i] = _select(c["fail_p"][i] * act, q1b, q1p)
        nxt["q2p"][i] = _select(c["fail_p"][i] * act, q2b, q2p)
        nxt["q1b"][i] = _select(c["fail_b"][i] * (1 - act), q1p, q1b)
        nxt["q2b"][i] = _select(c["fail_b"][i] * (1 - act), q2p, _select(c["switch"][i], q2p, q2b))
    nxt["z_hat"], nxt["f_hat"], nxt["rho_hat"] = (list(law.xc_next[k * n:(k + 1) * n, 0]) for k in range(3))
    s_next = sp.Matrix([v for k, _ in STATE for v in nxt[k]] + [st["time"][0] + dt])
    prog.output("tau", law.tau, "N m", "saturated joint torque command (finite for any reading)")
    prog.output("s_next", s_next, "mixed", "tick state after dt")
    e1, e2, td, sat = (law.diag[k * n:(k + 1) * n, 0] for k in range(4))
    eta_now = [sp.Matrix(nxt["etap"]), sp.Matrix(nxt["etab"])]
    prog.output("diag", sp.Matrix.vstack(c["Rp"], c["Rb"], *eta_now, c["D"], c["active"], c["fail_p"],
                                         c["fail_b"], c["unisolated"], e1, e2, td, sat),
                "mixed", "[" + ", ".join(DIAG) + "]")
    return prog
