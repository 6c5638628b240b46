"""Sensor fault tolerance through the firmware tick <robot>_ftc_tick (ED-7220C, 1 kHz,
friction on).  Sensing: two encoders per joint, each quantised at 48 counts per degree
with 1e-4 rad white noise of its own; velocity only from the observers.  The shipped
defaults: controller gains 60 rad/s, linear observers at 80 rad/s, thresholds derived from the
encoders (detection 1.7 mrad, docs/sensor_ftc.md), 5 blamed ticks to latch an encoder."""
import numpy as np
import pytest
from conftest import ROOT

from ftc_core.campaign import draw, spec
from ftc_core.design import gains_for_bandwidth, tick_params
from ftc_core.faults import ActuatorFault
from ftc_core.sensor_faults import SensorFault
from ftc_core.simulate import simulate_ftc
from ftc_core.trajectory import Sinusoid

SENSING = dict(q_quantum=np.radians(1 / 48), noise_std=1e-4, seed=3)
MOTION = [Sinusoid(0.0, 0.3, 0.2, ramp=1.0), Sinusoid(-0.5, 0.25, 0.25, ramp=1.0),
          Sinusoid(0.8, 0.3, 0.3, ramp=1.0), Sinusoid(0.3, 0.3, 0.35, ramp=1.0),
          Sinusoid(0.0, 0.5, 0.4, ramp=1.0)]
WAIST, SHOULDER, ELBOW = 0, 1, 2


@pytest.fixture(scope="module")
def params(robot):
    return tick_params(robot, gains_for_bandwidth(robot, 60.0, dt=1e-3))


@pytest.fixture(scope="module")
def fault_free(robot, params):
    return simulate_ftc(robot, MOTION, 10.0, params, **SENSING)


def _campaign_run(file: str, seed: int, index: int):
    """Run `index` of `ftc campaign campaigns/<file> --seed <seed>` as drawn (its fault and references)."""
    return draw.draw(spec.load(ROOT / "campaigns" / file), seed, index)


def _with_and_without_sensor_ftc(robot, params, run, seed: int, **faults):
    """A campaign draw's motion run 10 s with `faults`, on noise seed `seed`: the shipped tick,
    and the same tick with sensor FTC off (the primary in the loop, f_hat adapting)."""
    return tuple(simulate_ftc(robot, run.references, 10.0, p, **faults, **dict(SENSING, seed=seed))
                 for p in (params, params.with_(sensor_ftc=False)))


def _alarms(res) -> float:
    return sum(res.diag_block(k).max() for k in ("failp", "failb", "unisolated"))


def test_fault_free_observer_velocity_error_is_bounded(fault_free):
    """After 1 s: RMS velocity error <= 0.008 rad/s, max <= 0.035 rad/s per joint (measured
    0.0045-0.0047 and 0.017-0.020: the encoder's quantisation, 3.6e-4 rad, through the
    observers' 80 rad/s), and tracking within 0.1 mrad RMS (measured 0.050-0.054)."""
    err = fault_free.velocity_estimate()[1000:] - fault_free.qd[1000:]
    assert np.all(np.sqrt(np.mean(err**2, axis=0)) <= 0.008)
    assert np.all(np.abs(err).max(axis=0) <= 0.035)
    assert np.all(fault_free.rms_error(1.0) <= 1e-4)


def test_no_false_alarms_over_100_fault_free_runs(robot, params):
    for seed in range(100):
        res = simulate_ftc(robot, MOTION, 10.0, params, q_quantum=SENSING["q_quantum"],
                           noise_std=1e-4, seed=seed)
        assert _alarms(res) == 0, f"false alarm with noise seed {seed}"


@pytest.mark.parametrize("joint", [WAIST, SHOULDER, ELBOW])
def test_abrupt_primary_offset_is_isolated_and_tracking_recovers(robot, params, fault_free, joint):
    res = simulate_ftc(robot, MOTION, 10.0, params,
                       sensor_faults=[SensorFault(joint, "primary", "offset", 5.0, 0.3)], **SENSING)
    isolated = res.isolation_time(joint, "primary")
    assert isolated - 5.0 <= 0.005                                   # measured 4 ms (the persistence)
    assert res.isolation_time(joint, "backup") == np.inf
    assert res.active_backup[int(round(isolated / res.dt)), joint]   # switched in the same tick
    window = (isolated + 0.5, 10.0)
    assert res.rms_error(*window)[joint] <= 2 * fault_free.rms_error(*window)[joint]
    k = int(round(isolated / res.dt))           # no torque jump at the switch: the two encoders'
    around = np.abs(np.diff(res.tau[k - 20:k + 50], axis=0)).max(axis=0)   # estimates differ by
    assert np.all(around <= 0.03 * robot.limits.tau_max)     # their noise only (measured <= 2.2 %)
    others = [j for j in range(robot.n) if j != joint]
    assert _alarms_on(res, others) == 0
    assert res.diag_block("unisolated")[:, joint].max() == 0          # isolated, so never unisolated


def _alarms_on(res, joints) -> float:
    return sum(res.diag_block(k)[:, joints].max() for k in ("failp", "failb", "unisolated"))


def _detection_delay(res, joint, t0) -> float:
    detected = (res.diag_block("detected")[:, joint] > 0.5) & (res.t[:-1] >= t0)
    return res.t[:-1][np.argmax(detected)] - t0 if detected.any() else np.inf


@pytest.mark.parametrize("encoder", ["primary", "backup"])
@pytest.mark.parametrize("joint", [WAIST, SHOULDER, ELBOW])
@pytest.mark.parametrize("rate", [0.05, -0.05])
def test_slow_drift_is_detected_at_once_and_reported_never_blamed(robot, params, joint, encoder, rate):
    """A 0.05 rad/s drift is detected when the encoders part by thr_disagree (1.7 mrad, so
    about 34 ms; measured 26-35 ms over the 12 cases).  It is a velocity step of 0.05 rad/s,
    which neither the jump nor the injection test can tell from the model error they allow
    for, so the tick reports it as unisolated to the end, latches nothing and keeps its
    encoder: with the backup drifting tracking is untouched, with the primary drifting the
    arm does what it does without sensor FTC (the servo application stops it,
    docs/sensor_ftc.md)."""
    fault = SensorFault(joint, encoder, "drift", 2.0, rate)
    res = simulate_ftc(robot, MOTION, 10.0, params, sensor_faults=[fault], **SENSING)
    assert _detection_delay(res, joint, 2.0) <= 0.04
    assert res.isolation_time(joint, "primary") == res.isolation_time(joint, "backup") == np.inf
    assert res.diag_block("unisolated")[res.t[:-1] >= 2.05, joint].all()
    assert not res.active_backup[:, joint].any()
    off = simulate_ftc(robot, MOTION, 10.0, params.with_(sensor_ftc=False), sensor_faults=[fault], **SENSING)
    assert res.rms_error(7.0, 10.0)[joint] <= 1.01 * off.rms_error(7.0, 10.0)[joint] + 1e-4


def test_ambiguous_disagreement_is_reported_not_guessed(robot, params):
    """Encoders 0.3 rad apart, each 0.15 rad from its observer, no injection evidence: the
    tick cannot tell which is wrong, so it reports 'unisolated' and suspects neither."""
    tick = robot.functions["ftc_tick"]
    layout = robot.manifest["controller"]["tick"]
    at = {e["name"]: e["offset"] for e in layout["state"]}
    q = np.zeros(robot.n)
    q[SHOULDER] = -0.35
    s = robot.ftc_tick_init(np.concatenate([q, q]))      # the tick's start: both observers at q, at rest
    y = np.zeros(2 * robot.n)
    y[SHOULDER], y[robot.n + SHOULDER] = -0.2, -0.5
    ref = np.zeros(3 * robot.n)
    ref[SHOULDER] = -0.35
    _, s_next, diag = tick(y, ref, s, params.vector(layout["params"]), 1e-3)
    block = lambda name: diag[layout["diag"].index(name) * robot.n + SHOULDER]
    assert block("unisolated") == 1 and block("failp") == 0 and block("failb") == 0
    assert s_next[at["cntp"] + SHOULDER] == 0 and s_next[at["cntb"] + SHOULDER] == 0


@pytest.mark.parametrize("kind", ["spikes", "dropouts"])
@pytest.mark.parametrize("joint", [WAIST, ELBOW])
def test_intermittent_faults_are_isolated_at_their_first_episode(robot, params, fault_free, joint, kind):
    fault = SensorFault(joint, "primary", kind, 2.0, 0.5, period=1.0, duty=0.02)
    res = simulate_ftc(robot, MOTION, 10.0, params, sensor_faults=[fault], **SENSING)
    isolated = res.isolation_time(joint, "primary")
    assert isolated - 2.0 <= 0.005                                   # measured 4 ms (the persistence)
    assert res.isolation_time(joint, "backup") == np.inf              # the healthy backup never blamed
    feeding = res.active_backup[:, joint]                             # backup from the latch on, and
    assert feeding[res.t[:-1] >= isolated].all() and not feeding[res.t[:-1] < isolated].any()  # not before
    assert res.rms_error(3.0, 10.0)[joint] <= 2 * fault_free.rms_error(3.0, 10.0)[joint]


@pytest.mark.parametrize("kind, magnitude", [("offset", 0.3), ("stuck", 0.0), ("gain", 0.5),
                                             ("nan", 0.0), ("out_of_range", 10.0), ("spikes", 0.5)])
def test_backup_fault_with_healthy_primary_is_isolated_without_switching(robot, params, kind, magnitude):
    """Isolated in the 5-tick persistence, except the stuck backup: the shoulder moves slowly
    there (0.05 rad/s), too little evidence, so it is reported unisolated (measured: detected
    after 79 ms, unisolated to the end).  The healthy primary is never blamed and keeps
    feeding back."""
    fault = SensorFault(SHOULDER, "backup", kind, 3.0, magnitude, period=1.0, duty=0.02)
    res = simulate_ftc(robot, MOTION, 10.0, params, sensor_faults=[fault], **SENSING)
    if kind == "stuck":
        assert res.isolation_time(SHOULDER, "backup") == np.inf
        assert res.diag_block("unisolated")[:, SHOULDER].sum() * res.dt >= 6.5    # measured 6.79 s
    else:
        assert res.isolation_time(SHOULDER, "backup") - 3.0 <= 0.005
    assert res.isolation_time(SHOULDER, "primary") == np.inf
    assert not res.active_backup[:, SHOULDER].any()


@pytest.mark.parametrize("kind, magnitude", [("stuck", 0.0), ("gain", 0.5), ("nan", 0.0),
                                             ("out_of_range", 10.0)])
def test_other_primary_faults_switch_to_the_backup(robot, params, fault_free, kind, magnitude):
    res = simulate_ftc(robot, MOTION, 10.0, params,
                       sensor_faults=[SensorFault(ELBOW, "primary", kind, 3.0, magnitude)], **SENSING)
    delay = res.isolation_time(ELBOW, "primary") - 3.0
    assert delay <= (0.03 if kind == "stuck" else 0.005)               # measured: stuck 23 ms, others 4 ms
    assert res.active_backup[-1, ELBOW]
    assert res.rms_error(5.0, 10.0)[ELBOW] <= 2 * fault_free.rms_error(5.0, 10.0)[ELBOW]


def test_without_sensor_ftc_the_same_fault_degrades_tracking(robot, params, fault_free):
    fault = SensorFault(ELBOW, "primary", "offset", 5.0, 0.3)
    off = simulate_ftc(robot, MOTION, 10.0, params.with_(sensor_ftc=False), sensor_faults=[fault], **SENSING)
    on = simulate_ftc(robot, MOTION, 10.0, params, sensor_faults=[fault], **SENSING)
    window = (7.0, 10.0)
    assert off.rms_error(*window)[ELBOW] > 0.1                         # measured 0.30 rad
    assert off.rms_error(*window)[ELBOW] > 100 * on.rms_error(*window)[ELBOW]


def test_tick_torque_is_finite_for_any_reading(robot, params):
    """Random states and garbage readings (NaN, +-Inf, 1e300, out of range) straight into the
    generated tick: the torque is always finite and within its limit."""
    tick = robot.functions["ftc_tick"]
    layout = robot.manifest["controller"]["tick"]
    p = params.vector(layout["params"])
    rng = np.random.default_rng(0)
    garbage = np.array([np.nan, np.inf, -np.inf, 1e300, -1e300, 50.0, -50.0])
    s = np.zeros(layout["state_size"])
    for k in range(300):
        y = rng.uniform(-1, 1, 2 * robot.n)
        bad = rng.random(2 * robot.n) < 0.4
        y[bad] = rng.choice(garbage, bad.sum())
        ref = np.concatenate([rng.uniform(-1, 1, robot.n), rng.uniform(-1, 1, 2 * robot.n)])
        tau, s_next, diag = tick(y, ref, s, p, 1e-3)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= robot.limits.tau_max + 1e-12)
        assert np.all(np.isfinite(s_next)) and np.all(np.isfinite(diag))
        s = s_next


def test_a_reading_stuck_at_rest_does_not_wind_f_hat_up(robot, params):
    """A primary stuck while the arm holds still: the frozen reading is off the true angle by
    up to half a count plus its noise, a constant error the loop cannot remove.  Adapting on it
    winds f_hat up until the joint breaks away with the stuck reading still in the loop, and
    the law's friction compensation at the stuck observer's small velocity pushes the joint the
    way the reading never shows.  Once the feeding reading has not changed for frozen_ticks
    (50 ms) the tick holds f_hat and takes the friction model at rest.  Measured, seeds 3-7 on
    every joint: max error 0.05-1.14 mrad, |f_hat| <= 0.185 N m.  With neither
    (frozen_ticks = 10**9) the wrist roll (seed 3) runs away 8.5 rad and the elbow (seed 6)
    slides 7.1 rad; with the hold alone the elbow slid the same 7 rad."""
    from ftc_core.trajectory import Hold

    hold = [Hold(0.0), Hold(-0.5), Hold(0.8), Hold(0.3), Hold(0.0)]
    stuck = lambda joint: [SensorFault(joint, "primary", "stuck", 2.0)]
    neither = params.with_(frozen_ticks=10**9)
    for joint, seed in ((0, 3), (1, 3), (3, 3), (4, 3), (2, 6)):
        res = simulate_ftc(robot, hold, 10.0, params, sensor_faults=stuck(joint), **dict(SENSING, seed=seed))
        assert np.abs(res.error[:, joint]).max() <= 1.5e-3, joint                # measured <= 1.14 mrad
        assert np.abs(res.f_hat[:, joint]).max() <= 0.25, joint                  # measured <= 0.185 N m
        if joint in (2, 4):
            unheld = simulate_ftc(robot, hold, 10.0, neither, sensor_faults=stuck(joint), **dict(SENSING, seed=seed))
            assert np.abs(unheld.error[:, joint]).max() > 0.5, joint             # measured 7.1 and 8.5 rad


def test_a_healthy_encoder_that_follows_its_joint_out_of_range_is_not_failed(robot, params):
    """Run 1381 of `ftc campaign campaigns/ed7220c_slow.toml`: the elbow primary sticks during a
    slow sinusoid and the joint runs away behind it, out of its range, before the model test
    latches the stuck primary (1.9 s after the onset, measured, noise seeds 0-2).  Out there
    the backup reads the truth, within range_jump of its observer, so it stays valid and is
    never latched failed; the disagreement is reported unisolated until then, for the
    application's stop.  With range_jump 0 the range alone decides: the healthy backup is
    latched (0.58 s after the onset) and the elbow spins 63 rad, as 9 runs of 2000 in the
    campaign did before range_jump."""
    run = _campaign_run("ed7220c_slow.toml", 1, 1381)
    assert (run.fault_class, run.joint, run.encoder, run.motion) == ("sensor_stuck", ELBOW, "primary", "sinusoid")
    sense = dict(SENSING, sensor_faults=[SensorFault(ELBOW, "primary", "stuck", run.onset)], seed=0)
    res = simulate_ftc(robot, run.references, 10.0, params, **sense)
    q = res.x[:, ELBOW]
    assert (q.min() < robot.limits.q_min[ELBOW] - 0.2) or (q.max() > robot.limits.q_max[ELBOW] + 0.2)
    assert res.isolation_time(ELBOW, "backup") == np.inf
    assert res.isolation_time(ELBOW, "primary") <= run.onset + 2.2                  # measured +1.91 s
    assert res.diag_block("unisolated")[:, ELBOW].max() == 1
    range_only = simulate_ftc(robot, run.references, 10.0, params.with_(range_jump=0.0), **sense)
    assert range_only.isolation_time(ELBOW, "backup") < np.inf
    assert np.abs(range_only.error[:, ELBOW]).max() > 10                            # measured 63 rad


def test_a_stuck_primary_the_elbow_runs_away_behind_is_latched_at_any_disagreement(robot, params):
    """Run 105 of `ftc campaign campaigns/ed7220c.toml --seed 2`: the elbow primary sticks
    during a waypoint move and the joint runs away from it.  The active encoder's observer is
    modelled at the feedback, exactly, so the model test may blame it at any disagreement (a
    healthy one's |d| stays below thr_model); the backup's model, shifted from the feedback,
    makes its |d| large too, and the stuck primary's exceeds it by thr_model only 0.65-0.79 s
    after the onset (measured, noise seeds 0-3), when the joint is 1.5-2.2 rad off.  Then the
    backup feeds back and the joint returns.  Confined to |D| < 0.25 rad, as before, the
    primary was never latched; without sensor FTC the elbow spins 125 rad."""
    run = _campaign_run("ed7220c.toml", 2, 105)
    assert (run.fault_class, run.joint, run.encoder, run.motion) == ("sensor_stuck", ELBOW, "primary", "waypoints")
    sense = dict(SENSING, sensor_faults=[SensorFault(ELBOW, "primary", "stuck", run.onset)])
    for seed in range(4):
        res = simulate_ftc(robot, run.references, 10.0, params, **dict(sense, seed=seed))
        assert res.isolation_time(ELBOW, "primary") <= run.onset + 0.9, seed         # measured +0.65-0.79 s
        assert res.isolation_time(ELBOW, "backup") == np.inf
        assert np.abs(res.error[:, ELBOW]).max() <= 2.6, seed                         # measured 1.5-2.2 rad
        assert np.abs(res.error[-500:, ELBOW]).max() <= 0.003, seed                   # back: measured 1.5-1.6 mrad
    off = simulate_ftc(robot, run.references, 10.0, params.with_(sensor_ftc=False), **sense)
    assert np.abs(off.error[:, ELBOW]).max() > 100                                    # measured 125 rad


CRAFTED_Q = np.array([0.0, -0.5, 0.8, 0.3, 0.0])     # the crafted ticks' readings and reference


def _one_tick(robot, p, joint: int, disagreement: float, crafted: dict) -> dict:
    """One tick from a crafted state: both encoders read CRAFTED_Q but the joint's backup, which
    reads `disagreement` less; the observers start at their readings, at rest
    (ftc_tick_init), with the joint's `crafted` state entries set.  Gives the joint's entries of
    s_next by name."""
    tick, layout = robot.functions["ftc_tick"], robot.manifest["controller"]["tick"]
    index = {e["name"]: e["offset"] + joint for e in layout["state"] if e["size"] > joint}
    y = np.concatenate([CRAFTED_Q, CRAFTED_Q])
    y[robot.n + joint] -= disagreement
    s = robot.ftc_tick_init(y)
    for name, value in crafted.items():
        s[index[name]] = value
    ref = np.concatenate([CRAFTED_Q, np.zeros(2 * robot.n)])
    _, s_next, _ = tick(y, ref, s, p.vector(layout["params"]), 1e-3)
    return {name: s_next[i] for name, i in index.items()}


def test_the_model_test_blames_the_active_encoder_anywhere_and_the_other_only_near_the_feedback(robot, params):
    """One tick from a crafted elbow state, long after the detection began (only the model test
    can blame), one observer injecting 1.5 thr_model more than the other: the active encoder's
    observer is modelled at the feedback, so it is blamed at any disagreement; the other's model
    is moved from the feedback's state, so it is blamed only while |D| < linear_range and the
    observers' velocities differ by less than velocity_range."""
    from ftc_core.design import MAX_VELOCITY_RANGE

    def blamed(p, disagreement, active, injecting, velocity_gap=0.0) -> dict:
        crafted = {"ndet": 2 * p.evidence_window, "active": active,
                   "dp" if injecting == "primary" else "db": 1.5 * p.thr_model[ELBOW],
                   "q2b" if active == 0 else "q2p": velocity_gap}
        s_next = _one_tick(robot, p, ELBOW, disagreement, crafted)
        return {encoder: s_next["cnt" + encoder[0]] for encoder in ("primary", "backup")}

    assert params.linear_range[ELBOW] == 0.25
    assert blamed(params, 1.0, 0, "primary") == {"primary": 1, "backup": 0}        # active: at any |D|
    assert blamed(params, 1.0, 1, "primary") == {"primary": 0, "backup": 0}        # inactive, |D| beyond 0.25
    assert blamed(params, 0.1, 0, "backup") == {"primary": 0, "backup": 1}         # inactive, near
    fast = 1.5 * params.velocity_range[ELBOW]
    assert blamed(params, 0.1, 0, "backup", fast) == {"primary": 0, "backup": 0}   # ... but at another velocity
    unlimited = params.with_(velocity_range=np.full(robot.n, MAX_VELOCITY_RANGE))
    assert blamed(unlimited, 0.1, 0, "backup", fast) == {"primary": 0, "backup": 1}
    assert blamed(params, 1.0, 1, "backup", fast) == {"primary": 0, "backup": 1}   # active backup: anywhere


def test_the_model_test_blames_an_encoder_only_while_the_others_injection_is_within_the_bound(robot, params):
    """One tick from a crafted elbow state, long after the detection began (only the model test
    can blame), one observer injecting 2.5 thr_model and the other 0.9 or 1.2 thr_model, of
    either sign.  The gap is beyond thr_model each time, but it is evidence only while the
    other observer's |d| is within thr_model: then "this encoder is faulty" needs no unknown
    torque, and "the other one is" needs one.  With both beyond it, an unknown torque (an
    actuator fault) reaches both observers; one encoder's fault can then make its observer's
    |d| smaller, not larger, and the larger |d| blamed the healthy encoder (bench/combined_faults.py
    run 217, and run 237 with --seed 2).  The active primary is judged at |D| = 1 rad, the
    inactive backup near the feedback, at 0.1 rad; the baseline is the other observer's d, so
    only one injection moved from it (two that moved alike hold the test back: the next test)."""
    thr = params.thr_model[ELBOW]

    def counts(disagreement, injecting, other_d) -> tuple:
        other = "db" if injecting == "primary" else "dp"
        crafted = {"ndet": 2 * params.evidence_window, "active": 0, "base": other_d * thr,
                   "d" + injecting[0]: 2.5 * thr, other: other_d * thr}
        s_next = _one_tick(robot, params, ELBOW, disagreement, crafted)
        return s_next["cntp"], s_next["cntb"]

    for disagreement, injecting, blamed in ((1.0, "primary", (1, 0)), (0.1, "backup", (0, 1))):
        for other_d in (0.9, -0.9):
            assert counts(disagreement, injecting, other_d) == blamed
        for other_d in (1.2, -1.2):
            assert counts(disagreement, injecting, other_d) == (0, 0)


def test_once_both_injections_moved_alike_the_model_test_blames_only_a_reading_that_shows_no_motion(robot, params):
    """One tick from a crafted elbow state, long after the detection began (only the model test
    can blame), the active primary's observer injecting 2.5 thr_model and the backup's 0.2.
    Once this detection has seen both injections move from the baseline alike (the same sign,
    both beyond thr_injection) or both beyond thr_model, an unknown torque has reached the
    joint, and a small |d| no longer clears an encoder: a drifting backup's own signature can
    cancel the torque (bench/combined_faults.py run 250, and run 226 with --seed 4).  The
    memory (tqs) then holds the model test back, but for a reading unchanged for frozen_ticks
    while the other moves, which no torque explains (a stuck primary the joint runs away
    behind).  The memory is set by such a tick and ends with the detection."""
    thr, thr_injection = params.thr_model[ELBOW], params.thr_injection[ELBOW]

    def tick(disagreement=1.0, **crafted) -> dict:
        state = dict({"ndet": 2 * params.evidence_window, "active": 0, "dp": 2.5 * thr, "db": 0.2 * thr}, **crafted)
        return _one_tick(robot, params, ELBOW, disagreement, state)

    assert tick()["cntp"] == 1 and tick()["tqs"] == 0                 # a clean reference: blamed
    assert tick(tqs=1)["cntp"] == 0 and tick(tqs=1)["tqs"] == 1       # after a common move: not
    frozen = dict(nfp=params.frozen_ticks, ylp=CRAFTED_Q[ELBOW])      # the primary unchanged so long
    assert tick(tqs=1, **frozen)["cntp"] == 1                         # ... unless it shows no motion
    for dp, db, seen in ((1.5, 1.5, 1), (-1.5, -1.5, 1), (1.5, -1.5, 0), (1.5, 0.5, 0)):
        assert tick(dp=dp * thr_injection, db=db * thr_injection)["tqs"] == seen
    assert tick(dp=1.2 * thr, db=-1.2 * thr)["tqs"] == 1              # neither explains the torque
    assert tick(disagreement=0.0, tqs=1)["tqs"] == 0                  # ends with the detection


def test_a_drifting_backup_then_an_actuator_fault_on_its_joint_does_not_run_the_arm_away(robot, params):
    """Run 226 of `bench/combined_faults.py --seed 4`: the shoulder's backup drifts at
    -0.183 rad/s from 3.84 s, reported unisolated, and a -9.35 N m actuator fault comes at
    7.90 s.  Both injections stepped by about -15 rad/s^2 at the fault; then the backup's,
    its drift's own signature adding, stayed within thr_model while the primary's passed it,
    and the healthy primary was latched at 8.48 s: the shoulder ran 1.12 rad off on the
    drifting reading, where without sensor FTC it stays within 5.5 mrad.  The step the two
    shared now holds the model test back: nothing is latched and the shoulder stays within
    6.2-6.4 mrad, 1.16-1.17x sensor FTC off's worst (noise seeds 0-3)."""
    run = _campaign_run("ed7220c.toml", 1, 226)
    kw = dict(faults=[ActuatorFault(SHOULDER, "abrupt", 7.8986, -9.3491)],
              sensor_faults=[SensorFault(SHOULDER, "backup", "drift", 3.8406, -0.18258)])
    for seed in range(4):
        res, off = _with_and_without_sensor_ftc(robot, params, run, seed, **kw)
        assert res.isolation_time(SHOULDER, "primary") == np.inf
        worst = np.abs(res.error[:, SHOULDER]).max()
        assert worst <= 0.01 and worst <= 1.3 * np.abs(off.error[:, SHOULDER]).max()


def test_a_drifting_backup_then_an_actuator_fault_does_not_get_the_healthy_primary_latched(robot, params):
    """Run 217 of `bench/combined_faults.py`: the waist's backup drifts at +0.053 rad/s from
    3.78 s, reported unisolated, and a -6.73 N m actuator fault comes at 5.97 s during a dwell.
    Both observers inject the fault's acceleration, but the drifting backup's own friction, at
    the drift's speed, cancels 17 rad/s^2 of it: the primary's |d| passed the backup's by
    thr_model and the healthy primary was latched 1.5 s after the fault (the waist then 0.33 rad
    off on the drifting reading).  The backup's |d| is beyond thr_model too, so nothing is
    blamed now: the waist stays within 9.1-9.2 mrad, against 7.5-7.7 without sensor FTC (noise
    seeds 0-3)."""
    run = _campaign_run("ed7220c.toml", 1, 217)
    actuator = ActuatorFault(WAIST, "abrupt", 5.9715, -6.729)
    kw = dict(faults=[actuator], sensor_faults=[SensorFault(WAIST, "backup", "drift", 3.7836, 0.0532)])
    for seed in range(4):
        res, off = _with_and_without_sensor_ftc(robot, params, run, seed, **kw)
        assert res.isolation_time(WAIST, "primary") == np.inf
        worst = np.abs(res.error[:, WAIST]).max()
        assert worst <= 0.01 and worst <= 1.3 * np.abs(off.error[:, WAIST]).max()


@pytest.mark.parametrize("index, joint, actuator, sensor, bound", [
    (208, SHOULDER, (4.8746, 18.643), (2.4712, -0.067198), 1.25),
    (200, ELBOW, (5.0881, 3.413), (3.0487, -0.0877), 1.5),
], ids=["neither_observer_explains_the_torque", "both_injections_moved_alike"])
def test_f_hat_adapts_while_unisolated_once_the_detection_has_seen_an_unknown_torque(robot, params, index, joint,
                                                                                     actuator, sensor, bound):
    """A backup drifts, reported unisolated, then an actuator fault comes on its joint.  f_hat
    used to hold while the detection was unisolated, since the feedback may be wrong, so the
    fault went uncompensated.  Once the detection has seen an unknown torque reach both
    observers, it reaches the joint whichever encoder is faulty, and f_hat adapts to it as it
    does without sensor FTC (noise seeds 0-3; nothing is latched):
      - run 208 of `bench/combined_faults.py`: the shoulder's backup at -0.067 rad/s from
        2.47 s, +18.6 N m at 4.87 s.  Both |d| go beyond thr_model.  8.6-8.7 mrad RMS after
        the fault, 6.1-6.2x the loop without sensor FTC, became 1.46-1.48 mrad, 1.04-1.05x;
      - run 200 of `--seed 2`: the elbow's backup at -0.088 rad/s from 3.05 s, +3.41 N m at
        5.09 s, whose acceleration stays within thr_model in the healthy primary's observer;
        both injections moved from the baseline alike.  4.3-4.6 mrad, 5.9-6.2x, became
        0.94-0.98 mrad, 1.27-1.34x."""
    run = _campaign_run("ed7220c.toml", 1, index)
    fault = ActuatorFault(joint, "abrupt", *actuator)
    kw = dict(faults=[fault], sensor_faults=[SensorFault(joint, "backup", "drift", *sensor)])
    for seed in range(4):
        res, off = _with_and_without_sensor_ftc(robot, params, run, seed, **kw)
        assert res.isolation_time(joint, "primary") == res.isolation_time(joint, "backup") == np.inf
        after, without = (r.rms_error(fault.t0, 10.0)[joint] for r in (res, off))
        assert after <= bound * without


def test_the_detection_age_falls_back_only_while_the_encoders_agree(robot, params):
    """One tick from a crafted elbow state, the primary's observer injecting 1.5 thr_injection
    beyond the baseline (below thr_model, so only the injection test can blame).  The detection's
    age rises one per detected tick and falls one per agreeing tick, within [0, 2 W]
    (W = evidence_window), and the injection test blames only while the age is within W: a
    new or young detection blames the primary; one that begins again a few ticks after a long
    one ended (age 2 W - 3) does not, since the baseline, held through the long detection, has
    not been low-passed again."""
    window = params.evidence_window
    injection = {"dp": 1.5 * params.thr_injection[ELBOW]}
    assert 1.5 * params.thr_injection[ELBOW] < params.thr_model[ELBOW]
    apart = 10 * params.thr_disagree[ELBOW]

    def after(age, disagreement):
        s_next = _one_tick(robot, params, ELBOW, disagreement, dict(injection, ndet=age))
        return s_next["ndet"], s_next["cntp"]

    assert after(0, apart) == (1, 1)                       # a new detection: the baseline is fresh
    assert after(window // 2, apart) == (window // 2 + 1, 1)
    assert after(2 * window - 3, apart) == (2 * window - 2, 0)     # begun again after a long one
    assert after(2 * window, apart) == (2 * window, 0)     # the age stops at 2 W
    assert after(2 * window - 3, 0.0) == (2 * window - 4, 0)       # agreeing: the age falls one
    assert after(0, 0.0) == (0, 0)


def test_a_stuck_backup_the_joint_sweeps_through_does_not_get_the_healthy_primary_latched(robot, params):
    """Run 1650 of `ftc campaign campaigns/ed7220c_model_error.toml --seed 2`: the wrist roll's
    backup sticks during a waypoint move, the plant's wrist-roll friction 54 % of the model's.
    The detection lasts 3 s while the moves reverse the friction both observers miss, so the
    baseline held since it began goes stale (the primary's d moves from -15.9 to +16.4
    rad/s^2).  Then the joint sweeps back through the stuck angle, |D| is below
    thr_disagree / 2 for two ticks, and the detection begins again.  Its age used to restart at
    0, so the stale baseline counted as fresh: the injection test blamed the healthy primary
    (latched at 8.43 s) and the wrist roll spun 96 rad on the stuck backup; seed 4 run 271 did
    the same (177 rad).  Now the age falls two ticks and stays beyond evidence_window: the
    primary keeps feeding back, the disagreement is reported unisolated, and the joint stays
    within 10 mrad of its reference (measured 8.1-8.7 mrad, noise seeds 0-3)."""
    wrist_roll = 4
    run = _campaign_run("ed7220c_model_error.toml", 2, 1650)
    assert (run.fault_class, run.joint, run.encoder, run.motion) == ("sensor_stuck", wrist_roll, "backup", "waypoints")
    scale = np.concatenate([run.mass_scale, run.inertia_scale, run.friction_scale])
    for seed in range(4):
        res = simulate_ftc(robot, run.references, 10.0, params, plant_scale=scale,
                           sensor_faults=[SensorFault(wrist_roll, "backup", "stuck", run.onset)],
                           **dict(SENSING, seed=seed))
        assert res.isolation_time(wrist_roll, "primary") == np.inf
        assert np.abs(res.error[:, wrist_roll]).max() <= 0.01
        assert res.diag_block("unisolated")[:, wrist_roll].max() == 1


def test_no_encoder_is_blamed_while_the_other_reading_shows_no_motion(robot, params):
    """One tick from a crafted elbow state, the encoders 0.1 rad apart, one observer injecting
    1.5 thr_model: blamed by the model test (long after the detection began) or the injection
    test (a new detection, 1.5 thr_injection), but only while the other encoder's reading has
    changed within frozen_ticks.  A reading unchanged that long shows no motion: a joint moved
    by an actuator fault with that encoder stuck reads the same as a still joint whose other
    reading moved, so the moving one is not blamed (docs/sensor_ftc.md, *Known gaps*)."""
    still = int(params.frozen_ticks)
    apart = 0.1
    readings = {"primary": CRAFTED_Q[ELBOW], "backup": CRAFTED_Q[ELBOW] - apart}

    def counts(injecting: str, other_still: int, age: int, injection: float) -> tuple:
        other = "backup" if injecting == "primary" else "primary"
        crafted = {"ndet": age, "d" + injecting[0]: injection,
                   "yl" + other[0]: readings[other], "nf" + other[0]: other_still - 1}
        s_next = _one_tick(robot, params, ELBOW, apart, crafted)
        return s_next["cntp"], s_next["cntb"], s_next["nf" + other[0]]

    model, injection, window = 1.5 * params.thr_model[ELBOW], 1.5 * params.thr_injection[ELBOW], params.evidence_window
    assert injection < params.thr_model[ELBOW] and apart < params.linear_range[ELBOW]
    for injecting, blamed in (("primary", (1, 0)), ("backup", (0, 1))):
        for age, size in ((2 * window, model), (0, injection)):
            assert counts(injecting, still - 1, age, size) == (*blamed, still - 1)    # it moved 49 ticks ago
            assert counts(injecting, still, age, size) == (0, 0, still)              # unchanged for 50


def test_a_stuck_backup_then_an_actuator_fault_latches_the_stuck_one(robot, params):
    """Run 3 of `bench/combined_faults.py`: the shoulder's backup sticks at 1.51 s while the
    shoulder holds, and a -19.6 N m actuator fault at 2.36 s moves it.  Only the primary's
    observer sees the fault's acceleration, so its residual and injection tests used to blame the
    healthy primary: latched, and the shoulder ran away on the stuck backup (70 rad RMS).  The
    backup's reading, unchanged since it stuck, now blocks them: the detection is unisolated 6-8
    ms after the fault, then the stuck backup is latched 41-43 ms after it (its survivor, the
    primary, moves).  The shoulder stays within 20.1-20.3 mrad, against 17.4-17.6 without sensor
    FTC (noise seeds 0-3)."""
    run = _campaign_run("ed7220c.toml", 1, 3)
    actuator = ActuatorFault(SHOULDER, "abrupt", 2.357, -19.6)
    kw = dict(faults=[actuator], sensor_faults=[SensorFault(SHOULDER, "backup", "stuck", 1.5146)])
    for seed in range(4):
        res, off = _with_and_without_sensor_ftc(robot, params, run, seed, **kw)
        assert res.isolation_time(SHOULDER, "primary") == np.inf
        assert res.isolation_time(SHOULDER, "backup") <= actuator.t0 + 0.06
        worst = np.abs(res.error[:, SHOULDER]).max()
        assert worst <= 0.025 and worst <= 1.25 * np.abs(off.error[:, SHOULDER]).max()


def test_a_stuck_primary_then_an_actuator_fault_is_reported_and_no_healthy_encoder_latched(robot, params):
    """Run 202 of `bench/combined_faults.py`: the wrist pitch's primary sticks at 2.14 s on a
    hold, and a +1.24 N m actuator fault at 2.81 s moves the joint behind it.  It used to get the
    healthy backup latched.  The readings are those of a still joint whose backup moved, so
    neither is blamed now: the tick reports the disagreement unisolated 7-11 ms after the fault,
    the stop the application makes of it (docs/sensor_ftc.md, *The safe reaction*).  The tick
    alone keeps the stuck primary in the loop, as the loop without sensor FTC does, and the joint
    runs away the same way (93-112 rad, noise seeds 0-3)."""
    wrist_pitch = 3
    run = _campaign_run("ed7220c.toml", 1, 202)
    actuator = ActuatorFault(wrist_pitch, "abrupt", 2.8148, 1.243)
    kw = dict(faults=[actuator], sensor_faults=[SensorFault(wrist_pitch, "primary", "stuck", 2.1446)])
    for seed in range(4):
        res, off = _with_and_without_sensor_ftc(robot, params, run, seed, **kw)
        assert res.isolation_time(wrist_pitch, "backup") == np.inf
        assert res.isolation_time(wrist_pitch, "primary") == np.inf
        unisolated = res.diag_block("unisolated")[:, wrist_pitch]
        assert unisolated.max() == 1 and np.argmax(unisolated > 0) * 1e-3 <= actuator.t0 + 0.015
        assert np.abs(res.error[:, wrist_pitch]).max() <= 1.01 * np.abs(off.error[:, wrist_pitch]).max()


def test_a_suspect_active_encoder_coasts_and_keeps_the_loop_until_it_is_latched(robot, params):
    """Run 681 of `ftc campaign campaigns/ed7220c_model_error.toml --seed 5`: the wrist-pitch
    primary sticks in a dwell, and the next waypoint move runs the joint away from it (the
    plant's wrist-pitch friction 57 % of the model's).  The injection test blames the stuck
    primary right at its threshold, a tick on, a tick off.  The feedback used to hop to the
    backup's observer on every blamed tick and back: each hop changed the model both observers
    run on, the backup's residual passed the primary's by thr_residual, and the young
    detection's jump test latched the healthy backup 0.25-0.26 s after the onset on noise seeds
    0, 2 and 4 of 0-5; the wrist pitch then spun 85 rad on the stuck reading, as without sensor
    FTC.  Now the suspect primary's observer coasts on the model and keeps feeding back: on every
    seed the primary is latched 0.24-0.27 s after the onset, the joint is at most 57-169 mrad off
    and within 0.9 mrad of its reference at the end (measured, seeds 0-5)."""
    wrist_pitch = 3
    run = _campaign_run("ed7220c_model_error.toml", 5, 681)
    assert (run.fault_class, run.joint, run.encoder, run.motion) == ("sensor_stuck", wrist_pitch, "primary", "waypoints")
    scale = np.concatenate([run.mass_scale, run.inertia_scale, run.friction_scale])
    sense = dict(SENSING, plant_scale=scale, sensor_faults=[SensorFault(wrist_pitch, "primary", "stuck", run.onset)])
    for seed in range(4):
        res = simulate_ftc(robot, run.references, 10.0, params, **dict(sense, seed=seed))
        assert res.isolation_time(wrist_pitch, "backup") == np.inf, seed
        assert res.isolation_time(wrist_pitch, "primary") <= run.onset + 0.3, seed     # measured +0.24-0.27 s
        assert np.abs(res.error[:, wrist_pitch]).max() <= 0.25, seed                   # measured 57-169 mrad
        assert np.abs(res.error[-500:, wrist_pitch]).max() <= 0.002, seed              # measured 0.6-0.9 mrad
    off = simulate_ftc(robot, run.references, 10.0, params.with_(sensor_ftc=False), **sense)
    assert np.abs(off.error[:, wrist_pitch]).max() > 50                                # measured 84 rad


def test_the_observers_dead_band_cuts_the_chatter_in_motion_and_is_closed_at_rest(robot, params):
    """The dead band (design.OBSERVER_DEADBAND_COUNTS, a third of a count) on MOTION: the
    fault-free torque chatter (the campaign's metric: RMS of tau minus its 20 ms moving average)
    falls to at most 0.66x the plain observers' on every joint (measured 0.613-0.633x over
    seeds 3-10, with glibc's FMA/AVX2 paths on and off), for at most 1.6x their tracking RMS
    (measured 1.27-1.50x: the worst joint's ratio of two RMS errors below a count moves with the
    seed and with libm's last bits, 1.34x at this seed and 1.50x with FMA off; all below 0.08
    mrad, up to 0.075).  With every reference held still the band is closed: the tick is bit for
    bit the plain observers' one."""
    from ftc_core.campaign.metrics import chatter
    from ftc_core.trajectory import Hold

    plain = params.with_(obs_deadband=0.0)
    banded, unbanded = (simulate_ftc(robot, MOTION, 10.0, p, **SENSING) for p in (params, plain))
    assert np.all(params.obs_deadband > 0)
    assert np.all(chatter(banded.tau.T, 20) <= 0.66 * chatter(unbanded.tau.T, 20))
    assert np.all(banded.rms_error(1.0) <= 1.6 * unbanded.rms_error(1.0))
    assert np.all(banded.rms_error(1.0) <= 8e-5)
    hold = [Hold(0.0), Hold(-0.5), Hold(0.8), Hold(0.3), Hold(0.0)]
    still, still_plain = (simulate_ftc(robot, hold, 2.0, p, **SENSING) for p in (params, plain))
    assert np.array_equal(still.tau, still_plain.tau) and np.array_equal(still.s, still_plain.s)
