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
| `detected` | bool | sensor fault on this joint: the tick suspected one of its encoders at or after the onset (an invalid reading or \\|R\\| beyond thr_residual for a tick, i.e. a suspect counter > 0, or \\|y_p − y_b\\| > thr_disagree) |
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
faulty reading q + e, fed to the model, must change the torque it predicts by at least
`isolable_torque` × tau_max on some joint, for `visible_time` without a break: gravity,
G(q with q_j + e) − G(q), and steady-state friction at the reading's velocity,
F_ss(q̇_j + ė) − F_ss(q̇_j) with F_ss(v) = sgn(v) g(v) + σ₂ v.  e is the fault's own error
(gain, offset, drift, stuck), without noise, on the run's true trajectory.  An offset on a
joint at rest whose angle enters no gravity term is therefore not isolable; the same offset
on a loaded shoulder is.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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


def columns(joint_names) -> list[tuple[str, str]]:
    return RUN_FIELDS + [(f"{name}.{m}", kind) for name in joint_names for m, kind in JOINT_FIELDS]


@dataclass
class Trace:
    """What the metrics read of one variant over the whole run (N ticks, N + 1 states).

    A variant continued from the fault-free twin at tick `start` holds its own values only from
    tick (and state) `start` on; before it, it equals the twin, and the metrics read the twin
    there (whole(): a series over the whole run)."""

    e: np.ndarray          # (N + 1, n) true error q - q_d
    q: np.ndarray          # (N + 1, n) true angle
    qd: np.ndarray         # (N + 1, n) true velocity
    tau: np.ndarray        # (N, n) commanded torque
    sat: np.ndarray        # (N, n) torque at its limit
    y: np.ndarray          # (N, 2n) readings [primary, backup]
    diag: dict             # name -> (N, n): Rp, Rb, etap, etab, D, failp, failb, unisolated
    cnt: dict              # "p", "b" -> (N, n) suspect counters after each tick
    f_hat: np.ndarray      # (N + 1, n)
    rho_hat: np.ndarray    # (N + 1, n)
    f_true: np.ndarray     # (N, n)
    loe: np.ndarray        # (N, n)
    start: int = 0         # first tick simulated by this variant

    @classmethod
    def of(cls, res, start: int = 0) -> "Trace":
        names = ("Rp", "Rb", "etap", "etab", "D", "failp", "failb", "unisolated")
        return cls(res.error, res.q, res.qd, res.tau, res.saturated, res.y,
                   {k: res.diag_block(k) for k in names},
                   {t: res.state_block("cnt" + t)[1:] for t in ("p", "b")}, res.f_hat, res.rho_hat,
                   res.fault_torque, res.loe, start)

    def whole(self, series: np.ndarray, twin: np.ndarray) -> np.ndarray:
        """`series`, one of this variant's arrays, over the whole run: before `start`, the same
        array of the fault-free twin (`twin`)."""
        return series if self.start == 0 else np.concatenate([twin[:self.start], series[self.start:]])


def _value(x):
    """A parquet/JSON value: non-finite floats become null."""
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _rising(flag: np.ndarray) -> np.ndarray:
    return np.flatnonzero(np.diff(np.concatenate([[0], flag.astype(int)])) == 1)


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
    e = trace.whole(trace.e, ff.e)
    return bool(not np.all(np.isfinite(e)) or np.abs(e).max() > bound)


def _rms_cols(x: np.ndarray) -> list:
    """Per-column RMS (None for no rows)."""
    return list(np.sqrt(np.mean(np.square(x), axis=0))) if x.shape[0] else [None] * x.shape[1]


def _max_cols(x: np.ndarray) -> list:
    """Per-column max |x|, inf where a value is not finite (None for no rows)."""
    if not x.shape[0]:
        return [None] * x.shape[1]
    finite = np.all(np.isfinite(x), axis=0)
    return list(np.where(finite, np.abs(np.nan_to_num(x)).max(axis=0), math.inf))


def chatter(tau: np.ndarray, window: int) -> np.ndarray:
    """Per joint RMS of tau minus its centred moving average over `window` ticks."""
    if window < 2 or tau.shape[0] < window:
        return np.zeros(tau.shape[1])
    total = np.cumsum(np.vstack([np.zeros((1, tau.shape[1])), tau]), axis=0)
    avg = (total[window:] - total[:-window]) / window
    lo = (window - 1) // 2
    return np.sqrt(np.mean((tau[lo:lo + avg.shape[0]] - avg) ** 2, axis=0))


def steady_friction(v: np.ndarray, f: dict) -> np.ndarray:
    """Steady-state LuGre friction sgn(v) g(v) + sigma2 v (z at its fixed point)."""
    g = f["fc"] + (f["fs"] - f["fc"]) * np.exp(-np.abs(v / f["vs"]) ** f["stribeck_exponent"])
    return np.sign(v) * g + f["sigma2"] * v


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
    """See the module docstring: the model-visible torque of the fault error e (N,) from tick k0."""
    if kind in ("nan", "dropouts", "out_of_range"):
        return True
    dt = campaign.dt
    window = slice(k0, e.size)
    e_w, q_w, qd_w = e[window], q[window], qd[window]
    q_read = q_w.copy()
    q_read[:, joint] += e_w
    tau_max = np.array(campaign.limits["tau_max"])
    dg = np.abs(robot.gravity(q_read) - robot.gravity(q_w)) / tau_max
    f = robot.manifest["joints"][joint]["friction"]
    de = np.gradient(e_w, dt) if e_w.size > 1 else np.zeros_like(e_w)
    df = np.abs(steady_friction(qd_w[:, joint] + de, f) - steady_friction(qd_w[:, joint], f)) / tau_max[joint]
    visible = (dg.max(axis=1) >= campaign.detection["isolable_torque"]) | \
              (df >= campaign.detection["isolable_torque"])
    return _first_stretch(visible, int(round(campaign.detection["visible_time"] / dt))) is not None


def joint_metrics(campaign, config, run, main: Trace, ff: Trace, off: Trace | None, k0: int | None,
                  sensors, robot) -> list[dict]:
    """The JOINT_FIELDS of every joint (see the module docstring), one dict per joint."""
    dt = campaign.dt
    n_ticks, n = main.tau.shape
    faulty = k0 is not None
    split = k0 if faulty else n_ticks + 1            # before the onset every variant is the fault-free twin
    cols = {"rms_before": _rms_cols(ff.e[:split]), "max_before": _max_cols(ff.e[:split])}
    none = [None] * n
    cols["rms_after"] = _rms_cols(main.e[k0:]) if faulty else none
    cols["max_after"] = _max_cols(main.e[k0:]) if faulty else none
    cols["rms_after_fault_free"] = _rms_cols(ff.e[k0:]) if faulty else none
    cols["rms_after_no_ftc"] = _rms_cols(off.e[k0:]) if off is not None else none
    cols["max_after_no_ftc"] = _max_cols(off.e[k0:]) if off is not None else none
    cols["saturation_time"] = list(main.whole(main.sat, ff.sat).sum(axis=0) * dt)
    chatter_ticks = int(round(campaign.detection["chatter_window"] / dt))
    cols["chatter"] = list(chatter(main.whole(main.tau, ff.tau), chatter_ticks))
    before = _peaks(ff, slice(0, min(split, n_ticks)))
    after = _peaks(main, slice(k0, None)) if faulty else None
    for name in before:
        cols[f"peak_{name}_before"] = before[name]
        cols[f"peak_{name}_after"] = after[name] if faulty else none
    window = slice(k0, None) if faulty else slice(None)
    cols["f_error_rms"] = _rms_cols(main.f_hat[:-1][window] - main.f_true[window])
    cols["rho_hat_end"] = list(main.rho_hat[-1])
    cols["rho_error_end"] = list(np.abs(main.rho_hat[-1] - main.loe[-1]))
    cols["rho_hat_max"] = list(main.whole(main.rho_hat, ff.rho_hat).max(axis=0))
    flags = {name: main.whole(main.diag[name], ff.diag[name]) > 0.5 for name in ("failp", "failb", "unisolated")}
    out = [{k: v[j] for k, v in cols.items()} for j in range(n)]
    for j in range(n):
        out[j].update(_alarms(campaign, config, run, j, main, ff, k0, sensors, robot, flags))
    return [{k: _value(v) for k, v in d.items()} for d in out]


def _peaks(trace: Trace, window: slice) -> dict:
    """Per joint, the peaks over the ticks `window` of |y_p - y_b| (valid readings), |R| and |eta|
    (the larger of the two encoders'), 0 for an empty window."""
    n = trace.tau.shape[1]
    y = trace.y[window]
    valid = np.isfinite(y[:, :n]) & np.isfinite(y[:, n:])
    d = trace.diag
    series = {"D": np.where(valid, np.abs(np.nan_to_num(d["D"][window])), 0.0),
              "R": np.nan_to_num(np.maximum(np.abs(d["Rp"][window]), np.abs(d["Rb"][window]))),
              "eta": np.nan_to_num(np.maximum(np.abs(d["etap"][window]), np.abs(d["etab"][window])))}
    return {name: list(x.max(axis=0, initial=0.0)) for name, x in series.items()}


def _alarms(campaign, config, run, j: int, main: Trace, ff: Trace, k0, sensors, robot, flags: dict) -> dict:
    """Detection, isolation, isolability and alarms of joint j (flags: the whole run's failp,
    failb and unisolated, booleans)."""
    dt = campaign.dt
    n_ticks, n = main.tau.shape
    mine = (not run.fault_free and run.encoder is not None and run.joint == j)
    failed = {enc: flags["fail" + tag][:, j] for enc, tag in ENCODER_TAGS.items()}
    starts = {enc: _rising(f) for enc, f in failed.items()}
    out = dict.fromkeys(("detected", "detection_delay", "visible", "visible_delay", "detection_after_visible",
                         "reading_error_at_detection", "isolated_encoder", "isolation_correct",
                         "isolation_delay", "reading_error_at_isolation", "isolable"))
    if mine:
        suspect = (main.cnt["p"][k0:, j] > 0) | (main.cnt["b"][k0:, j] > 0) | \
                  (np.abs(main.diag["D"][k0:, j]) > config.threshold[j])
        k_det = k0 + int(np.argmax(suspect)) if suspect.any() else None
        out["detected"] = k_det is not None
        col = j + (0 if run.encoder == "primary" else n)
        reading_error = np.abs(main.y[:, col] - main.q[:-1, j])
        reading_error[~np.isfinite(main.y[:, col])] = math.inf
        if k_det is not None:
            out["detection_delay"] = (k_det - k0) * dt
            out["reading_error_at_detection"] = reading_error[k_det]
        k_vis = _first_stretch(reading_error[k0:] >= campaign.detection["visible_error"],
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
            out["reading_error_at_isolation"] = reading_error[latched[run.encoder]]
        out["isolable"] = isolable(robot, campaign, run.fault_class.split("_", 1)[1], j,
                                   fault_error(sensors, col, ff.q[:-1, j]), ff.q[:-1], ff.qd[:-1], k0)
    healthy = false_alarms = 0
    for enc, ks in starts.items():
        injected = mine and run.encoder == enc
        for k in ks:
            healthy += not injected
            false_alarms += not (injected and k >= k0)
    unisolated = _rising(flags["unisolated"][:, j])
    false_alarms += sum(1 for k in unisolated if not (mine and k >= k0))
    out.update(healthy_latched=healthy, unisolated_reports=int(unisolated.size), false_alarms=int(false_alarms))
    return out
