"""The sensor FTC of one joint in the firmware tick, in five stages (docs/sensor_ftc.md):

    validate -> form_residuals -> isolate -> observe -> select_feedback

Each stage takes the joint's parameters and state (codegen/tick_state.py) and the records of
the stages before it, binds its values in the tick's Program and gives a frozen record.  The
observers are corrected after isolation: a suspect encoder's observer is not corrected (it
coasts on the model), so a faulty reading drags neither it nor the torque.  The order of the
stages is the order of the generated C."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from . import observers
from .logic import either, flag, guard, select
from .program import Program
from .tick_state import JointMemory, JointParams, Pair, per_encoder
from .trigpoly import exact


@dataclass(frozen=True)
class EncoderReading:
    """An encoder's reading after validation."""
    valid: sp.Expr       # 0/1
    y: sp.Expr           # the reading it may use: its observer's prediction when invalid
    residual: sp.Expr    # R = y - q1, 0 when invalid
    last: sp.Expr        # the last valid raw reading (this one when valid)
    ticks_unchanged: sp.Expr  # ticks the raw reading has not changed; an invalid one resets it
    frozen: sp.Expr      # 0/1: unchanged for frozen_ticks, so it shows no motion of the joint


@dataclass(frozen=True)
class Residuals:
    """The joint's disagreement, its detection and the blame tests' gaps (primary minus backup)."""
    disagreement: sp.Expr     # D = y_primary - y_backup
    detected: sp.Expr         # 0/1, |D| beyond thr_disagree (hysteresis), both valid, neither failed
    detection_age: sp.Expr    # ticks: up one per detected tick, down one per agreeing tick (ndet)
    residual_gap: sp.Expr     # |R_p| - |R_b|
    injection_gap: sp.Expr    # |d_p - baseline| - |d_b - baseline|
    model_gap: sp.Expr        # |d_p| - |d_b|
    unknown_torque: sp.Expr   # 0/1: neither explains it: an unknown torque reaches the joint
    torque_seen: sp.Expr      # 0/1: this detection has seen an unknown torque reach both observers (tqs)


@dataclass(frozen=True)
class Verdict:
    """What isolation decided about one encoder this tick."""
    held_back: sp.Expr        # 0/1: its reading does not correct its observer (suspect, or invalid)
    count: sp.Expr            # consecutive suspect ticks
    newly_failed: sp.Expr     # 0/1: latched failed at this tick
    failed: sp.Expr           # 0/1: latched failed


@dataclass(frozen=True)
class Isolation:
    """The joint's isolation: a verdict per encoder, which encoder is active, and whether a
    detection blames neither."""
    verdicts: Pair[Verdict]
    unisolated: sp.Expr       # 0/1
    active: sp.Expr           # 0/1: 1 the backup


@dataclass(frozen=True)
class Estimate:
    """An observer's correction and its corrected estimate now."""
    correction: observers.Correction
    q: sp.Expr
    v: sp.Expr


@dataclass(frozen=True)
class Feedback:
    """What the law is fed back for the joint."""
    q: sp.Expr
    v: sp.Expr
    use_b: sp.Expr            # 0/1: 1 the backup's observer feeds back


@dataclass(frozen=True)
class JointSensing:
    """Every stage's record for one joint: what the rest of the tick reads."""
    readings: Pair[EncoderReading]
    residuals: Residuals
    isolation: Isolation
    estimates: Pair[Estimate]
    feedback: Feedback


def sense(prog: Program, joint, readings: Pair, memory: JointMemory, params: JointParams) -> JointSensing:
    """The five stages for one joint (`joint`: its description, with q_min, q_max) from its two
    raw readings; gives every stage's record."""
    validated = validate(prog, joint, readings, memory, params)
    residuals = form_residuals(prog, validated, memory, params)
    isolation = isolate(prog, validated, residuals, memory, params)
    estimates = observe(prog, validated, isolation, memory, params)
    return JointSensing(validated, residuals, isolation, estimates,
                        select_feedback(prog, isolation, estimates))


def validate(prog: Program, joint, readings: Pair, memory: JointMemory, params: JointParams) -> Pair[EncoderReading]:
    """Stage 1: takes the raw readings (NaN, Inf allowed); gives per encoder its validity, the
    reading it may use (the observer's prediction when invalid) and its residual R.

    A reading is valid when it is finite and inside the joint's range (with a margin), or
    when it is beyond the range but within range_jump of its observer's prediction: an
    encoder that has followed its joint out of the range tells the truth (a joint running
    away behind a stuck reading does this), while an out-of-range fault jumps there.  Such a
    reading is then judged like any other, by the disagreement and the blame tests, which
    report it unisolated when nothing tells the encoders apart; it is not declared failed on
    the range alone."""
    low, high = exact(joint.q_min) - params.range_margin, exact(joint.q_max) + params.range_margin

    def one(raw, encoder) -> EncoderReading:
        predicted = encoder.observer.q1
        # NaN fails every comparison and +-Inf the range or the jump: the checks are the
        # finiteness check
        in_range = flag(raw >= low) * flag(raw <= high)
        valid = prog.let(either(in_range, flag(sp.Abs(raw - predicted) <= params.range_jump)), "ok")
        residual = prog.let(guard(valid, raw - predicted, 0), "R")
        # an invalid reading is not kept (the state stays finite)
        last = prog.let(guard(valid, raw, encoder.last_reading), "yl")
        unchanged = prog.let(valid * sp.Piecewise((encoder.ticks_unchanged + 1, sp.Abs(last - encoder.last_reading) <= 0),
                                                  (0, True)), "nf")
        return EncoderReading(valid, prog.let(predicted + residual, "ys"), residual, last, unchanged,
                              prog.let(flag(unchanged >= params.frozen_ticks), "fz"))
    return per_encoder(one, readings, memory.encoders)


def form_residuals(prog: Program, readings: Pair[EncoderReading], memory: JointMemory, params: JointParams) -> Residuals:
    """Stage 2, the residuals: takes the validated readings; gives D, the detection, the gaps
    between the encoders' residuals, injections against the baseline, and injections, whether
    neither observer explains the torque (neither |d| within thr_model), and whether this detection
    has seen an unknown torque reach both observers: at some tick neither explained it, or both
    injections had moved from the baseline the same way, each by more than thr_injection (the
    step an actuator fault gives both, where one encoder's fault moves one).  That memory lasts
    while the detection does."""
    primary, backup = memory.encoders
    both_valid = readings.primary.valid * readings.backup.valid
    healthy_pair = (1 - primary.failed) * (1 - backup.failed)
    disagreement = prog.let(readings.primary.y - readings.backup.y, "D")
    # a detection begins at thr_disagree and lasts while |D| > thr_disagree / 2 (no flicker); it
    # begins at thr_disagree / 2 too while an earlier one's age (below) has not run out
    lasting = flag(memory.detection_age > sp.Rational(1, 2))
    over = flag(sp.Abs(disagreement) > params.thr_disagree * (1 - lasting / 2))
    detected = prog.let(over * both_valid * healthy_pair, "det")
    # the age rises one per detected tick and falls one per tick of agreement, within
    # [0, 2 evidence_window], instead of restarting: the baseline is held while detected, so a
    # detection that ends for a few ticks (a stuck reading the joint sweeps through) and begins
    # again must not find it fresh.  After a long detection the tests against it are trusted
    # again once the encoders have agreed for evidence_window ticks (5 baseline time constants)
    detection_age = prog.let(sp.Min(sp.Max(memory.detection_age + 2 * detected - 1, 0),
                                    2 * params.evidence_window), "nd")
    # each observer's injection against the baseline, bound: SymPy would expand its products
    eta = per_encoder(lambda encoder: prog.let(encoder.observer.d - memory.baseline, "eta"), memory.encoders)
    deviation = per_encoder(sp.Abs, eta)
    residual_gap = prog.let(sp.Abs(readings.primary.residual) - sp.Abs(readings.backup.residual), "rg")
    injection_gap = prog.let(deviation.primary - deviation.backup, "ig")
    model_gap = prog.let(sp.Abs(primary.observer.d) - sp.Abs(backup.observer.d), "mg")
    # an observer whose |d| is within the model's bound explains the torque; with neither, an
    # unknown torque (an actuator fault) reaches the joint
    explained = per_encoder(lambda encoder: prog.let(flag(sp.Abs(encoder.observer.d) <= params.thr_model), "ex"),
                            memory.encoders)
    unknown_torque = prog.let(1 - either(explained.primary, explained.backup), "ut")
    alike = (flag(eta.primary * eta.backup > 0)
             * flag(sp.Min(deviation.primary, deviation.backup) > params.thr_injection))
    torque_seen = prog.let(detected * either(memory.torque_seen, alike, unknown_torque), "tq")
    return Residuals(disagreement, detected, detection_age, residual_gap, injection_gap, model_gap, unknown_torque,
                     torque_seen)


def isolate(prog: Program, readings: Pair[EncoderReading], residuals: Residuals, memory: JointMemory,
            params: JointParams) -> Isolation:
    """Stage 3: takes the readings and residuals; gives the blame's verdicts, the latches and
    the active encoder.

    An encoder is blamed only by evidence that a healthy encoder cannot produce (ftc_tick.py's
    docstring): a residual or injection gap beyond its threshold while the baseline is fresh,
    or a model gap beyond thr_model: for the active encoder at any time, for the other while |D|
    and the observers' velocity difference are within the linear and velocity ranges, and in
    both cases only until the detection has seen an unknown torque reach both observers
    (form_residuals).  Before, the smaller |d| is the clean one: "this encoder is faulty" needs
    no unknown torque, and "the other one is" needs one beyond model error.  After, an unknown
    torque (an actuator fault) is in both, and one encoder's fault can cancel part of it, so
    that the faulty observer's |d| is the smaller, then or seconds later, while its reading
    drifts on (bench/combined_faults.py runs 217 and 250, and 226 with --seed 4: the healthy
    primary was latched, and with --seed 4 the shoulder ran 1.1 rad off).  But for an encoder
    whose own reading has not changed for frozen_ticks while the other's moves: no torque
    explains a still reading of a moving joint (a stuck primary the joint runs away behind, on
    the UR5 at 2 rad/s, where the healthy backup's model error at that speed moved its injection
    with the stuck one's).  And every test blames only while the other encoder's reading shows
    the joint's motion: every test compares the two observers, which takes an actuator fault's
    acceleration to show in both alike, and a reading unchanged for frozen_ticks shows none.  A
    joint moved by an unknown torque with that encoder stuck then reads as a still joint whose
    other reading moved, so nothing blames the moving one: the detection is unisolated
    (bench/combined_faults.py: a stuck reading on a hold, then an actuator fault, latched the
    healthy encoder in 12 of 300 runs).  Suspect
    (blamed or invalid) for `persistence` consecutive ticks -> latched failed."""
    ftc_on = params.sensor_ftc
    # the baseline is the observers' common model mismatch when the detection began; the
    # mismatch moves with the motion, so the comparison with it is trusted only for a while
    fresh = flag(residuals.detection_age <= params.evidence_window)
    # the active encoder's observer is modelled at the feedback, exactly, so a healthy one's |d|
    # stays below thr_model however far the other has gone; the other observer's model is
    # shifted to first order from the feedback in gravity and takes the feedback's velocity in
    # the Coriolis terms, so it is trusted only near it
    primary, backup = memory.encoders
    near_feedback = (flag(sp.Abs(residuals.disagreement) < params.linear_range)
                     * flag(sp.Abs(primary.observer.q2 - backup.observer.q2) < params.velocity_range))

    def blame(sign: int, active: sp.Expr, own: EncoderReading, other: EncoderReading, hint: str) -> sp.Expr:
        fresh_evidence = fresh * either(flag(sign * residuals.residual_gap > params.thr_residual),
                                        flag(sign * residuals.injection_gap > params.thr_injection))
        model_evidence = (either(active, near_feedback) * flag(sign * residuals.model_gap > params.thr_model)
                          * either(1 - residuals.torque_seen, own.frozen))
        return prog.let(residuals.detected * (1 - other.frozen) * either(fresh_evidence, model_evidence), hint)
    blamed = Pair(blame(1, 1 - memory.active, readings.primary, readings.backup, "bp"),
                  blame(-1, memory.active, readings.backup, readings.primary, "bb"))
    unisolated = prog.let(ftc_on * residuals.detected * (1 - blamed.primary) * (1 - blamed.backup), "uni")

    def verdict(reading: EncoderReading, blamed_now, encoder) -> Verdict:
        suspect = prog.let(either(1 - reading.valid, blamed_now), "sus")
        held_back = prog.let(select(ftc_on, suspect, 1 - reading.valid), "frz")
        count = prog.let(suspect * (encoder.count + 1), "cnt")
        newly_failed = prog.let((1 - encoder.failed) * flag(count >= params.persistence) * ftc_on, "new")
        return Verdict(held_back, count, newly_failed, prog.let(either(encoder.failed, newly_failed), "fail"))
    verdicts = per_encoder(verdict, readings, blamed, memory.encoders)
    active = prog.let(either(memory.active, verdicts.primary.failed * (1 - verdicts.backup.failed)), "act")
    return Isolation(verdicts, unisolated, active)


def observe(prog: Program, readings: Pair[EncoderReading], isolation: Isolation, memory: JointMemory,
            params: JointParams) -> Pair[Estimate]:
    """Stage 4: takes the readings and the verdicts; gives each observer's correction and its
    estimate now.  A held-back reading does not correct its observer; with sensor FTC off
    only an invalid reading is held back."""
    gains = params.observer_gains

    def one(reading: EncoderReading, verdict: Verdict, encoder) -> Estimate:
        correction = observers.correction(prog, prog.let(reading.residual * (1 - verdict.held_back), "ec"), gains)
        q, v = observers.estimate(prog, encoder.observer, correction, gains, params.dt)
        return Estimate(correction, q, v)
    return per_encoder(one, readings, isolation.verdicts, memory.encoders)


def select_feedback(prog: Program, isolation: Isolation, estimates: Pair[Estimate]) -> Feedback:
    """Stage 5: takes the active encoder and the estimates; gives the feedback, the active
    encoder's observer.  While its reading is held back (blamed or invalid, not yet latched),
    that observer coasts on the model, uncorrected, so the suspect reading stays out of the
    loop.  The feedback does not hop to the other encoder before a latch: a hop changes the
    model both observers run on (the feeding observer's is the law's, the other's is moved
    from it) while the tests still judge them, and the other observer's residual jumps with
    it.  A stuck primary blamed a tick on, a tick off, got its healthy backup latched that way
    (`ftc campaign campaigns/ed7220c_model_error.toml --seed 5`, run 681)."""
    use_b = prog.let(isolation.active, "ub")
    q = prog.let(select(use_b, estimates.backup.q, estimates.primary.q), "qfb")
    return Feedback(q, prog.let(select(use_b, estimates.backup.v, estimates.primary.v), "vfb"), use_b)
