"""Sensor fault tolerance through the firmware tick <robot>_ftc_tick (ED-7220C, 1 kHz,
friction on).  Sensing: two encoders per joint, each quantised at 48 counts per degree
with 1e-4 rad white noise of its own; velocity only from the observers.  Controller gains
60 rad/s; thresholds 0.22 rad (the paper's, every joint); 5 ticks to declare a failure."""
import numpy as np
import pytest

from ftc_core.design import gains_for_bandwidth, tick_params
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


def _alarms(res) -> float:
    return sum(res.diag_block(k).max() for k in ("failp", "failb", "unisolated"))


def test_fault_free_observer_velocity_error_is_bounded(fault_free):
    """After 1 s: RMS velocity error <= 0.25 rad/s, max <= 0.8 rad/s per joint (measured
    0.06-0.18 and 0.2-0.57: encoder quantisation, 3.6e-4 rad, drives the STO's sgn terms),
    and tracking within 1 mrad RMS."""
    err = fault_free.velocity_estimate()[1000:] - fault_free.qd[1000:]
    assert np.all(np.sqrt(np.mean(err**2, axis=0)) <= 0.25)
    assert np.all(np.abs(err).max(axis=0) <= 0.8)
    assert np.all(fault_free.rms_error(1.0) <= 1e-3)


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
    k = int(round(isolated / res.dt))                                # no torque jump at the switch:
    around = np.abs(np.diff(res.tau[k - 20:k + 50], axis=0)).max(axis=0)   # no worse than the
    assert np.all(around <= np.abs(np.diff(fault_free.tau, axis=0)).max(axis=0))  # fault-free tick noise
    others = [j for j in range(robot.n) if j != joint]
    assert _alarms_on(res, others) == 0
    assert res.diag_block("unisolated")[:, joint].max() == 0          # isolated, so never unisolated


def _alarms_on(res, joints) -> float:
    return sum(res.diag_block(k)[:, joints].max() for k in ("failp", "failb", "unisolated"))


@pytest.mark.parametrize("encoder", ["primary", "backup"])
@pytest.mark.parametrize("joint", [WAIST, SHOULDER, ELBOW])
@pytest.mark.parametrize("rate", [0.05, -0.05])
def test_incipient_drift_is_isolated_before_twice_the_threshold(robot, params, joint, encoder, rate):
    res = simulate_ftc(robot, MOTION, 10.0, params,
                       sensor_faults=[SensorFault(joint, encoder, "drift", 2.0, rate)], **SENSING)
    other = "backup" if encoder == "primary" else "primary"
    assert res.isolation_time(joint, other) == np.inf
    drift_at_isolation = abs(rate) * (res.isolation_time(joint, encoder) - 2.0)
    # isolation waits for |y_primary - y_backup| > 0.22 rad (the paper's threshold), then the
    # 5-tick persistence: measured 0.2203-0.2206 rad over noise seeds 3-5 and all 12 cases
    assert 0.219 <= drift_at_isolation <= 0.222
    assert res.active_backup[-1, joint] == (encoder == "primary")


def test_ambiguous_disagreement_is_reported_not_guessed(robot, params):
    """Encoders 0.3 rad apart, each 0.15 rad from its observer, no injection evidence: the
    tick cannot tell which is wrong, so it reports 'unisolated' and suspects neither."""
    tick = robot.functions["ftc_tick"]
    layout = robot.manifest["controller"]["tick"]
    at = {e["name"]: e["offset"] for e in layout["state"]}
    s = np.zeros(layout["state_size"])
    s[at["q1p"] + SHOULDER] = s[at["q1b"] + SHOULDER] = -0.35
    s[at["tfailp"]:at["tfailp"] + robot.n] = s[at["tfailb"]:at["tfailb"] + robot.n] = -1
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
    fault = SensorFault(SHOULDER, "backup", kind, 3.0, magnitude, period=1.0, duty=0.02)
    res = simulate_ftc(robot, MOTION, 10.0, params, sensor_faults=[fault], **SENSING)
    assert res.isolation_time(SHOULDER, "backup") < 10.0
    assert res.isolation_time(SHOULDER, "primary") == np.inf
    assert not res.active_backup[:, SHOULDER].any()


@pytest.mark.parametrize("kind, magnitude", [("stuck", 0.0), ("gain", 0.5), ("nan", 0.0),
                                             ("out_of_range", 10.0)])
def test_other_primary_faults_switch_to_the_backup(robot, params, fault_free, kind, magnitude):
    res = simulate_ftc(robot, MOTION, 10.0, params,
                       sensor_faults=[SensorFault(ELBOW, "primary", kind, 3.0, magnitude)], **SENSING)
    delay = res.isolation_time(ELBOW, "primary") - 3.0
    assert delay <= (0.07 if kind == "stuck" else 0.005)               # measured: stuck 58-60 ms, others 4 ms
    assert res.active_backup[-1, ELBOW]
    assert res.rms_error(5.0, 10.0)[ELBOW] <= 2 * fault_free.rms_error(5.0, 10.0)[ELBOW]


@pytest.mark.parametrize("kind, magnitude, start", [("offset", 0.3, 5.0), ("drift", 0.05, 2.0)])
def test_without_sensor_ftc_the_same_faults_degrade_tracking(robot, params, fault_free, kind, magnitude, start):
    fault = SensorFault(ELBOW, "primary", kind, start, magnitude)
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
