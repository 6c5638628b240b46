"""Per-run metrics of a campaign: one row of DIR/runs.parquet per (run, configuration).

Every run is simulated as up to three variants on the same motion, encoder noise and plant:
  - the run itself (its fault, the configuration);
  - its fault-free twin (no fault);
  - its FTC-off twin (the fault; sensor faults: sensor_ftc off, so the primary always feeds
    back; actuator faults: adapt_f and adapt_rho off, the nominal law).
Windows: "before" is [0, onset), "after" [onset, end] (times of ticks and states on the 1 kHz
grid).  A fault-free run has no onset: its "before" is the whole run and its "after" fields
are null.  Errors are the true joint angle minus the reference, not the reading.

Row columns (run level):

| column | type | definition |
|---|---|---|
| `run`, `config` | int, str | run index, configuration label: the row's key |
| `fault_free`, `fault_class`, `joint`, `encoder` | | the drawn fault (null when fault-free; encoder null for actuator faults) |
| `onset` | s | fault time |
| `magnitude` | class unit | N m (additive actuator), rho (loe), rad (offset, spikes, out of range), rad/s (drift), relative (gain) |
| `fault_params`, `motion`, `references` | str | JSON: the fault's extra parameters; the motion generator; each joint's reference |
| `noise_seed` | int | the C loop's encoder-noise seed |
| `mass_scale`, `inertia_scale`, `friction_scale` | list | the plant's per-joint scale factors from the controller's model |
| `diverged`, `diverged_no_ftc`, `diverged_fault_free` | bool | some joint's true error exceeded `diverged` (0.5 rad) or went non-finite, in the run / its twins |
| `healthy_latched` | int | encoders latched failed that had no fault injected (all joints) |
| `false_alarms` | int | sum over joints of `false_alarms` |
| `c_time`, `cpu_time`, `wall_time` | s | CPU time inside the C loop calls (<robot>_ftc_loop, every variant), CPU time and wall time of the whole row (simulations and metrics) |

Per joint `<joint>.<metric>`:

| metric | unit | definition |
|---|---|---|
| `rms_before`, `max_before` | rad | RMS and max of \\|e\\| before the fault |
| `rms_after`, `max_after` | rad | after the fault |
| `rms_after_fault_free` | rad | the fault-free twin over the same window |
| `rms_after_no_ftc`, `max_after_no_ftc` | rad | the FTC-off twin over the same window |
| `saturation_time` | s | time the torque command spent at ±tau_max (whole run) |
| `chatter` | N m | RMS of τ minus its centred moving average over `chatter_window` (20 ms), whole run |
| `detected` | bool | sensor fault on this joint: the tick suspected one of its encoders at or after the onset (an invalid reading or a blamed encoder, i.e. a suspect counter > 0, or the tick's `detected`: \\|y_p − y_b\\| > thr_disagree) |
| `detection_delay` | s | from the onset to that tick |
| `visible` | bool | the faulty encoder's reading was ≥ `visible_error` (10 mrad) from the true angle, or NaN, for ≥ `visible_time` (20 ms) without a break |
| `visible_delay` | s | from the onset to the start of the first such stretch (the reading crossing 10 mrad) |
| `detection_after_visible` | s | detection time minus that crossing (negative: detected before it) |
| `reading_error_at_detection` | rad | \\|y − q\\| of the faulty encoder at detection (null for a NaN reading) |
| `isolated_encoder` | str | the first encoder of this joint latched failed at or after the onset |
| `isolation_correct` | bool | that is the faulty encoder |
| `isolation_delay` | s | from the onset to the latch of the faulty encoder |
| `reading_error_at_isolation` | rad | \\|y − q\\| of the faulty encoder at that latch (a drift's size when isolated) |
| `isolable` | bool | see below |
| `healthy_latched` | int | latches of this joint's encoders that had no fault injected on them |
| `unisolated_reports` | int | times the tick raised `unisolated` on this joint |
| `false_alarms` | int | latches and unisolated reports with no sensor fault on this joint and encoder before them (as in metrics.json) |
| `peak_D_before`, `peak_D_after` | rad | max \\|y_primary − y_backup\\| over valid readings |
| `peak_R_before`, `peak_R_after` | rad | max over both encoders of the residual \\|R\\| = \\|y − q̂\\| |
| `peak_eta_before`, `peak_eta_after` | rad/s² | max over both encoders of the filtered injection \\|η\\| |
| `f_error_rms` | N m | RMS of f̂ − f after the onset (whole run when fault-free) |
| `rho_hat_end`, `rho_error_end` | – | ρ̂ at the end and \\|ρ̂ − ρ\\| there |
| `rho_hat_max` | – | max ρ̂ over the run |

**Isolable** (sensor faults): a fault two encoders can blame on one of them through the model.
Invalid readings (NaN, dropouts, out of range) always are, by the range check.  Otherwise the
faulty reading y = q + e must fail to explain the torque that moves the true joint by at least
`isolable_torque` × tau_max on some joint, for `visible_time` without a break.  e is the fault's
own error (gain, offset, drift, stuck), without noise.
  - The torque is the model's along the true motion: the rigid body's M(q) q̈ + C(q, q̇) q̇ + G(q)
    plus the steady friction F_ss(q̇) = sgn(q̇) g(q̇) + σ₂ q̇.
  - The reading explains it by the rigid body's torque at (y, ẏ, ÿ) plus any friction a joint
    read at ẏ can have (`_friction_band`): F_ss over ẏ ± one count per `visible_time`, the
    velocity the encoder cannot resolve; and at rest (|ẏ| within that) anything stiction holds,
    up to F_ss at that velocity, about Fs.  The tick cannot tell a joint held by stiction from
    one that slides, so neither does this.
  - The true motion is the FTC-off twin's, the motion the fault itself produces: a stuck primary
    in the loop runs its joint away, a drifting one drags it.  A backup fault leaves it the
    fault-free motion.
An offset on a joint at rest whose angle enters no gravity term is therefore not isolable, nor
one on a held ED-7220C shoulder whose gravity change stiction holds (the shoulder's 2.2 N m at
home: offsets under about 0.4 rad).  A backup stuck while its joint moves slowly is not either: a
joint at rest at the stuck angle explains the same torques by stiction, so the other encoder could
as well be drifting.  A reading that drifts on a held joint is isolable: a joint sliding at the
drift's speed needs its sliding friction, which the held joint's torque does not show.
"""
from __future__ import annotations

import math

import numpy as np

from ..sensor_faults import SENSOR

STICTION_SPEED = 1e-6    # rad/s, far below any Stribeck speed (the ED-7220C's vs: 0.05 rad/s): F_ss there is Fs

ISOLABLE_CHUNK = 1000    # ticks per C call of isolable(), which stops at the first visible stretch

RUN_FIELDS = [  # (name, type): the run-level columns, in order
    ("run", "int"), ("config", "str"), ("fault_free", "bool"), ("fault_class", "str"), ("joint", "str"),
    ("encoder", "str"), ("onset", "float"), ("magnitude", "float"), ("fault_params", "str"),
    ("motion", "str"), ("references", "str"), ("noise_seed", "int"), ("mass_scale", "list"),
    ("inertia_scale", "list"), ("friction_scale", "list"), ("diverged", "bool"), ("diverged_no_ftc", "bool"),
    ("diverged_fault_free", "bool"), ("healthy_latched", "int"), ("false_alarms", "int"), ("c_time", "float"),
    ("cpu_time", "float"), ("wall_time", "float")]
JOINT_FIELDS = [
    ("rms_before", "float"), ("max_before", "float"), ("rms_after", "float"), ("max_after", "float"),
    ("rms_after_fault_free", "float"), ("rms_after_no_ftc", "float"), ("max_after_no_ftc", "float"),
    ("saturation_time", "float"), ("chatter", "float"), ("detected", "bool"), ("detection_delay", "float"),
    ("visible", "bool"), ("visible_delay", "float"), ("detection_after_visible", "float"),
    ("reading_error_at_detection", "float"), ("isolated_encoder", "str"), ("isolation_correct", "bool"),
    ("isolation_delay", "float"), ("reading_error_at_isolation", "float"), ("isolable", "bool"), ("healthy_latched", "int"),
    ("unisolated_reports", "int"), ("false_alarms", "int"),
    ("peak_D_before", "float"), ("peak_D_after", "float"), ("peak_R_before", "float"), ("peak_R_after", "float"),
    ("peak_eta_before", "float"), ("peak_eta_after", "float"), ("f_error_rms", "float"), ("rho_hat_end", "float"),
    ("rho_error_end", "float"), ("rho_hat_max", "float")]
ENCODER_TAGS = {"primary": "p", "backup": "b"}
_LARGEST = np.finfo(float).max


def columns(joint_names) -> list[tuple[str, str]]:
    return RUN_FIELDS + [(f"{name}.{m}", kind) for name in joint_names for m, kind in JOINT_FIELDS]


class Trace:
    """What the metrics read of one variant, per joint along time: block(name) is (n, ticks)
    (rows: joints, or encoders [primary, backup] for y), contiguous, so that reductions over time
    run along memory.

    A variant continued from the fault-free twin at tick `start` is simulated only from there
    on; before it, it equals the twin.  Its blocks begin at tick (state) `start`: since(name, k)
    reads from tick k >= start, whole(name, ff) the whole run with the twin's ticks before it.
    State blocks (q, qd, e, f_hat, rho_hat) have one column more than tick blocks (tau, sat, y,
    the tick's diag names, cntp, cntb after each tick, f_true, loe)."""

    STATES = ("q", "qd", "f_hat", "rho_hat")                                     # FtcResult properties
    TICKS = {"tau": "tau", "y": "y", "f_true": "fault_torque", "loe": "loe"}      # name: FtcResult field

    def __init__(self, res, start: int = 0, q_d: np.ndarray | None = None):
        self.res, self.start = res, start
        self._blocks: dict = {}
        self._q_d = q_d                # the reference's (n, N + 1) positions, if already transposed

    def q_d(self) -> np.ndarray:
        """(n, N + 1) the reference positions over the whole run (shared by the variants of a run)."""
        if self._q_d is None:
            self._q_d = np.ascontiguousarray(self.res.q_d.T)
        return self._q_d

    @classmethod
    def of(cls, res, start: int = 0, twin: "Trace | None" = None) -> "Trace":
        """The Trace of an FtcResult (twin: the fault-free Trace of the same run, whose
        transposed reference it shares)."""
        return cls(res, start, None if twin is None else twin.q_d())

    def block(self, name: str) -> np.ndarray:
        if name not in self._blocks:
            res, k = self.res, self.start
            if name == "e":
                value = self.block("q") - self.q_d()[:, k:]
            elif name == "sat":
                value = self.block("saturated") > 0.5
            else:
                if name in self.STATES:
                    view = getattr(res, name)[k:]
                elif name in ("cntp", "cntb"):
                    view = res.state_block(name)[k + 1:]
                elif name in self.TICKS:
                    view = getattr(res, self.TICKS[name])[k:]
                else:
                    view = res.diag_block(name)[k:]
                value = np.ascontiguousarray(view.T)
            self._blocks[name] = value
        return self._blocks[name]

    def since(self, name: str, k: int) -> np.ndarray:
        """Block `name` from tick (state) k on, k >= start."""
        assert k >= self.start, (name, k, self.start)
        return self.block(name)[:, k - self.start:]

    def whole(self, name: str, ff: "Trace") -> np.ndarray:
        """Block `name` over the whole run: the fault-free twin's before `start`."""
        own = self.block(name)
        return own if self.start == 0 else np.concatenate([ff.block(name)[:, :self.start], own], axis=1)

    def parts(self, name: str, ff: "Trace") -> list:
        """whole() as its pieces, to reduce without joining them."""
        own = self.block(name)
        return [own] if self.start == 0 else [ff.block(name)[:, :self.start], own]


def _value(x):
    """A parquet/JSON value: non-finite floats become null."""
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _rising(flags: np.ndarray) -> np.ndarray:
    """(n, N) booleans -> True where a row turns True (at column 0 if it starts True)."""
    edges = flags.copy()
    edges[:, 1:] &= ~flags[:, :-1]
    return edges


def _first_stretch(flag: np.ndarray, length: int) -> int | None:
    """First index of a run of at least `length` consecutive True values."""
    if length <= 1:
        return int(np.argmax(flag)) if flag.any() else None
    run = np.convolve(flag.astype(int), np.ones(length, dtype=int), mode="valid")
    hits = np.flatnonzero(run >= length)
    return int(hits[0]) if hits.size else None


def diverged(trace: Trace | None, ff: Trace, bound: float) -> bool | None:
    if trace is None:
        return None
    # np.max, not max(): Python's max keeps a finite first part over a NaN second one
    worst = np.max([np.abs(e).max() for e in trace.parts("e", ff)])     # NaN if a value is NaN
    return bool(not np.isfinite(worst) or worst > bound)


def _rms(x: np.ndarray) -> list:
    """Per-row RMS (None for no columns)."""
    return list(np.sqrt(np.mean(np.square(x), axis=1))) if x.shape[1] else [None] * x.shape[0]


def _max(x: np.ndarray) -> list:
    """Per-row max |x|, inf where a value is not finite (None for no columns)."""
    if not x.shape[1]:
        return [None] * x.shape[0]
    worst = np.abs(x).max(axis=1)          # NaN where a value is NaN, inf where one is infinite
    return list(np.where(np.isfinite(worst), worst, math.inf))


def chatter(tau: np.ndarray, window: int) -> np.ndarray:
    """Per joint RMS of tau (n, N) minus its centred moving average over `window` ticks."""
    if window < 2 or tau.shape[1] < window:
        return np.zeros(tau.shape[0])
    total = np.zeros((tau.shape[0], tau.shape[1] + 1))
    np.cumsum(tau, axis=1, out=total[:, 1:])
    avg = (total[:, window:] - total[:, :-window]) / window
    lo = (window - 1) // 2
    return np.sqrt(np.mean((tau[:, lo:lo + avg.shape[1]] - avg) ** 2, axis=1))


def fault_error(sensors, col: int, q: np.ndarray) -> np.ndarray:
    """The sensor fault's own reading error on the true angle q (N,), without noise."""
    e = (sensors.gain[:, col] - 1) * q + sensors.offset[:, col]
    stuck = sensors.stuck[:, col] > 0.5
    if stuck.any():
        held = q.copy()
        for k in np.flatnonzero(stuck):
            held[k] = held[k - 1] if k else q[0]
        e = np.where(stuck, held - q, e)
    return e


def isolable(robot, campaign, kind: str, joint: int, e: np.ndarray, q: np.ndarray, qd: np.ndarray,
             k0: int) -> bool:
    """See the module docstring: the model-visible torque of the fault error e (N,) on the
    trajectory q, qd (N, n) from tick k0."""
    if SENSOR[kind].invalid_reading:         # caught by the range check
        return True
    dt, window = campaign.dt, slice(k0, e.size)
    if e.size - k0 < 3:
        return False
    q_true, qd_true = q[window], qd[window]
    # a motion that blew up (a diverging twin) is judged while it is finite
    blown = np.flatnonzero(~(np.isfinite(q_true).all(axis=1) & np.isfinite(qd_true).all(axis=1)
                             & np.isfinite(e[window])))
    if blown.size:
        q_true, qd_true = q_true[:blown[0]], qd_true[:blown[0]]
        if q_true.shape[0] < 3:
            return False
    window = slice(k0, k0 + q_true.shape[0])
    qdd_true = np.gradient(qd_true, dt, axis=0)
    q_read, qd_read, qdd_read = q_true.copy(), qd_true.copy(), qdd_true.copy()
    q_read[:, joint] += e[window]
    qd_read[:, joint] = np.gradient(q_read[:, joint], dt)       # a stuck reading's is exactly 0
    qdd_read[:, joint] = np.gradient(qd_read[:, joint], dt)
    tau_max = np.array(campaign.limits["tau_max"])
    resolution = campaign.q_quantum / campaign.detection["visible_time"]
    length = int(round(campaign.detection["visible_time"] / dt))
    tail = np.zeros(0, dtype=bool)            # the last length - 1 flags before this chunk
    for start in range(0, q_true.shape[0], ISOLABLE_CHUNK):         # most isolable faults show early
        part = slice(start, start + ISOLABLE_CHUNK)
        # the friction the reading needs to explain the true torque, against the band it can have
        needed = (robot.rigid_body_torque(q_true[part], qd_true[part], qdd_true[part])
                  + robot.steady_friction(qd_true[part])
                  - robot.rigid_body_torque(q_read[part], qd_read[part], qdd_read[part]))
        low, high = _friction_band(robot, qd_read[part], resolution)
        gap = np.maximum(0.0, np.maximum(low - needed, needed - high)) / tau_max
        flags = np.concatenate([tail, gap.max(axis=1) >= campaign.detection["isolable_torque"]])
        if _first_stretch(flags, length) is not None:
            return True
        tail = flags[max(0, flags.size - length + 1):]
    return False


def _friction_band(robot, qd: np.ndarray, resolution: float) -> tuple[np.ndarray, np.ndarray]:
    """The friction torques (low, high), (k, n), that a joint read at velocity qd can have: the
    steady friction over qd +- resolution, and at rest (|qd| <= resolution) anything stiction
    holds, [-F(resolution), F(resolution)].  The resolution is at least STICTION_SPEED, where
    F is Fs, so that a reading at rest explains stiction with ideal encoders too."""
    resolution = max(resolution, STICTION_SPEED)
    samples = np.stack([robot.steady_friction(qd + s * resolution) for s in (-1.0, 0.0, 1.0)])
    low, high = samples.min(axis=0), samples.max(axis=0)
    hold = np.abs(samples).max(axis=0)
    at_rest = np.abs(qd) <= resolution
    return np.where(at_rest, -hold, low), np.where(at_rest, hold, high)


def joint_metrics(campaign, config, run, main: Trace, ff: Trace, off: Trace | None, k0: int | None,
                  sensors, robot) -> list[dict]:
    """The JOINT_FIELDS of every joint (see the module docstring), one dict per joint."""
    dt = campaign.dt
    n, n_ticks = main.block("tau").shape[0], main.res.tau.shape[0]
    faulty = k0 is not None
    split = k0 if faulty else n_ticks + 1            # before the onset every variant is the fault-free twin
    e_before = ff.block("e")[:, :split]
    cols = {"rms_before": _rms(e_before), "max_before": _max(e_before)}
    none = [None] * n
    cols["rms_after"] = _rms(main.since("e", k0)) if faulty else none
    cols["max_after"] = _max(main.since("e", k0)) if faulty else none
    cols["rms_after_fault_free"] = _rms(ff.since("e", k0)) if faulty else none
    cols["rms_after_no_ftc"] = _rms(off.since("e", k0)) if off is not None else none
    cols["max_after_no_ftc"] = _max(off.since("e", k0)) if off is not None else none
    cols["saturation_time"] = list(sum(s.sum(axis=1) for s in main.parts("sat", ff)) * dt)
    cols["chatter"] = list(chatter(main.whole("tau", ff), int(round(campaign.detection["chatter_window"] / dt))))
    before = _peaks(ff, 0, min(split, n_ticks))
    after = _peaks(main, k0, n_ticks) if faulty else None
    for name in before:
        cols[f"peak_{name}_before"] = before[name]
        cols[f"peak_{name}_after"] = after[name] if faulty else none
    k_from = k0 if faulty else 0
    cols["f_error_rms"] = _rms(main.since("f_hat", k_from)[:, :-1] - main.since("f_true", k_from))
    rho_hat = main.block("rho_hat")
    cols["rho_hat_end"] = list(rho_hat[:, -1])
    cols["rho_error_end"] = list(np.abs(rho_hat[:, -1] - main.block("loe")[:, -1]))
    cols["rho_hat_max"] = list(np.max([r.max(axis=1) for r in main.parts("rho_hat", ff)], axis=0))
    edges = {name: _rising(np.concatenate([part > 0.5 for part in main.parts(name, ff)], axis=1))
             for name in ("failp", "failb", "unisolated")}
    out = [{k: v[j] for k, v in cols.items()} for j in range(n)]
    for j in range(n):
        out[j].update(_alarms(campaign, config, run, j, main, ff, off, k0, sensors, robot, edges))
    return [{k: _value(v) for k, v in d.items()} for d in out]


def _peaks(trace: Trace, k_from: int, k_to: int) -> dict:
    """Per joint, the peaks over ticks k_from..k_to-1 of |y_p - y_b| (valid readings), |R| and
    |eta| (the larger of the two encoders'), 0 for no ticks."""
    d = {name: trace.since(name, k_from)[:, :k_to - k_from] for name in ("D", "Rp", "Rb", "etap", "etab")}
    y = trace.since("y", k_from)[:, :k_to - k_from]
    n = d["D"].shape[0]
    valid = np.isfinite(y[:n]) & np.isfinite(y[n:])
    series = {"D": (np.abs(d["D"]), valid),
              "R": (np.maximum(np.abs(d["Rp"]), np.abs(d["Rb"])), True),       # NaN if either is NaN
              "eta": (np.maximum(np.abs(d["etap"]), np.abs(d["etab"])), True)}
    # fmax skips NaN (a NaN tick counts as 0); an infinite peak becomes the largest float
    return {name: list(np.minimum(np.fmax.reduce(x, axis=1, where=where, initial=0.0), _LARGEST))
            for name, (x, where) in series.items()}


def _alarms(campaign, config, run, j: int, main: Trace, ff: Trace, off, k0, sensors, robot, edges: dict) -> dict:
    """Detection, isolation, isolability and alarms of joint j (edges: where the whole run's
    failp, failb and unisolated turn on, _rising)."""
    dt = campaign.dt
    n = main.block("tau").shape[0]
    mine = (not run.fault_free and run.encoder is not None and run.joint == j)
    starts = {enc: np.flatnonzero(edges["fail" + tag][j]) for enc, tag in ENCODER_TAGS.items()}
    out = dict.fromkeys(("detected", "detection_delay", "visible", "visible_delay", "detection_after_visible",
                         "reading_error_at_detection", "isolated_encoder", "isolation_correct",
                         "isolation_delay", "reading_error_at_isolation", "isolable"))
    if mine:                     # main is simulated from k0 on: its blocks' column i is tick k0 + i
        suspect = (main.since("cntp", k0)[j] > 0) | (main.since("cntb", k0)[j] > 0) | \
                  (main.since("detected", k0)[j] > 0.5)
        k_det = k0 + int(np.argmax(suspect)) if suspect.any() else None
        out["detected"] = k_det is not None
        col = j + (0 if run.encoder == "primary" else n)
        reading = main.since("y", k0)[col]
        reading_error = np.abs(reading - main.since("q", k0)[j, :-1])      # ticks k0..N-1
        reading_error[~np.isfinite(reading)] = math.inf
        if k_det is not None:
            out["detection_delay"] = (k_det - k0) * dt
            out["reading_error_at_detection"] = reading_error[k_det - k0]
        k_vis = _first_stretch(reading_error >= campaign.detection["visible_error"],
                               int(round(campaign.detection["visible_time"] / dt)))
        out["visible"] = k_vis is not None
        if k_vis is not None:
            out["visible_delay"] = k_vis * dt
            if k_det is not None:
                out["detection_after_visible"] = (k_det - k0 - k_vis) * dt
        latched = {enc: int(ks[0]) for enc, ks in starts.items() if ks.size and ks[0] >= k0}
        if latched:
            out["isolated_encoder"] = min(latched, key=latched.get)
            out["isolation_correct"] = out["isolated_encoder"] == run.encoder
        if run.encoder in latched:
            out["isolation_delay"] = (latched[run.encoder] - k0) * dt
            out["reading_error_at_isolation"] = reading_error[latched[run.encoder] - k0]
        motion = off if off is not None else ff        # the motion the fault produces (module docstring)
        q, qd = motion.whole("q", ff).T[:-1], motion.whole("qd", ff).T[:-1]
        out["isolable"] = isolable(robot, campaign, run.fault_class.split("_", 1)[1], j,
                                   fault_error(sensors, col, q[:, j]), q, qd, k0)
    healthy = false_alarms = 0
    for enc, ks in starts.items():
        injected = mine and run.encoder == enc
        for k in ks:
            healthy += not injected
            false_alarms += not (injected and k >= k0)
    unisolated = np.flatnonzero(edges["unisolated"][j])
    false_alarms += sum(1 for k in unisolated if not (mine and k >= k0))
    out.update(healthy_latched=healthy, unisolated_reports=int(unisolated.size), false_alarms=int(false_alarms))
    return out
