"""Metrics of a scenario run (metrics.json) and the check of a scenario's claims against them.

## metrics.json

One file per scenario: `{"scenario", "title", "file", "robot", "duration", "dt", "focus",
"paper", "variants": {label: {...}}, "claims": [...], "plots": [PNG names]}`.  Times are in s, angles in rad,
torques in N m.  `null` means "never" (not detected, not isolated, not recovered) or "not
applicable" (no fault, or no encoders in the "controller" loop).

Per variant: `loop` ("tick": the firmware tick <robot>_ftc_tick with two encoders and
observer velocity; "controller": the control law fed the measured position and velocity),
`friction`, `adapt_f`, `adapt_rho`, `friction_comp`, `sensor_ftc`, `faults` (one line
each), `fault_joints` ({"actuator": [...], "sensor": [...]}), `split_time` (the variant's
first fault; a fault-free variant uses the scenario's first fault, so that it is compared
over the same windows), `wall_time_s`, `diverged` and `divergence` (a diverged variant,
see ftc_core.scenario.running, has empty `joints`), and `joints`, per joint name:

| field | unit | definition |
|---|---|---|
| `rms_error_before`, `max_error_before` | rad | RMS and max of \\|q − q_d\\| over [0, split) (true joint angle, not the reading) |
| `rms_error_after`, `max_error_after` | rad | the same over [split, end]; null without a split |
| `rms_error_settled` | rad | RMS over [split + 1 s, end]: after-fault error with a fixed 1 s settling allowance |
| `recovery_band` | rad | 2 × `max_error_before`, at least one encoder count |
| `recovery_time` | s | see below; null: not recovered |
| `fault_estimate_rms_error` | N m | RMS of f̂ − f (estimated minus true additive actuator fault torque) over [split, end] (whole run without a split) |
| `loe_estimate_error` | – | \\|ρ̂ − ρ\\| at the end of the run (estimated minus true loss of effectiveness) |
| `detection_delay` | s | from this joint's first sensor fault to the first tick that suspects an encoder (a blamed encoder, an invalid reading, or the tick's detection: \\|y_primary − y_backup\\| beyond thr_disagree); null: no sensor fault here, or never |
| `isolation_delay` | s | from this joint's first sensor fault to the tick that latches *that* encoder as failed; null: never (always null with sensor FTC off) |
| `isolated_encoder` | – | the first encoder latched failed at or after that fault ("primary", "backup"), or null |
| `suspect_time` | s | total time the tick suspected an encoder of this joint (the same three tests) |
| `unisolated` | – | true if the tick reported a disagreement it could not blame on either encoder |
| `false_alarms` | count | alarm events (an encoder latched failed, or the start of an unisolated report) with no sensor fault injected on that joint and encoder before them |
| `switches` | count | changes of the encoder that feeds back |
| `active_encoder` | – | the encoder feeding back at the end ("primary" or "backup") |
| `peak_torque`, `rms_torque` | N m | max \\|τ\\| and RMS τ of the commanded (saturated) torque over the run |
| `saturation_time` | s | time the torque command spent at its limit ±tau_max |

**Recovery time.**  The fault *edges* are the instants any injected fault of the variant
switches on or off (an abrupt or incipient fault has one edge at t0; an intermittent one an
edge at every on and off switch).  After each edge e_k, the joint has recovered at the first
instant r_k from which \\|q − q_d\\| ≤ `recovery_band` until the next edge (or the end of the
run).  `recovery_time` = max_k (r_k − e_k): the worst recovery over all edges, 0 if the error
never left the band, null if at some edge the error was still outside the band when the next
edge came (or the run ended).  For a single fault this is "the first time after the fault
from which \\|e\\| stays below 2× the pre-fault max error".

Detection and isolation delays are relative to the joint's own first sensor fault; false
alarms count over the whole run.  The tick's quantities (residuals, alarms) are null in the
"controller" loop.

**Claims** (`claims` list): each entry repeats the file's claim and adds `value` (the metric,
or the ratio metric(variant) / metric(versus)) and `passed`: true, false, or null when not
checked (a variant it names was not run, or --fault / --compare changed the scenario; `skipped`
says which).  A claim on a diverged variant fails (`diverged`: true).  A
claim with `known_issue` states what the paper shows but is known to fail today; the text
says why.
"""
from __future__ import annotations

import math

import numpy as np

SENSOR_METRICS = ("detection_delay", "isolation_delay", "isolated_encoder", "suspect_time", "unisolated",
                  "false_alarms", "switches", "active_encoder")
JOINT_METRICS = ("rms_error_before", "max_error_before", "rms_error_after", "max_error_after",
                 "rms_error_settled", "recovery_band", "recovery_time", "fault_estimate_rms_error",
                 "loe_estimate_error",
                 *SENSOR_METRICS, "peak_torque", "rms_torque", "saturation_time")
SETTLE = 1.0      # s, the allowance of rms_error_settled


def _num(x):
    """A JSON value: finite float, else None."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if np.size(x) else math.nan


def fault_edges(variant, t: np.ndarray) -> np.ndarray:
    """Sorted instants (on the grid t) at which any fault of the variant switches on or off."""
    return np.array(sorted({te for fault in variant.faults for te, _ in fault.edges(t)}))


def recovery_time(t: np.ndarray, error: np.ndarray, edges: np.ndarray, band: float) -> float:
    """Worst time, over the edges, from an edge until |error| enters the band and stays there
    until the next edge (or the end); nan if it does not.  0 without edges."""
    worst = 0.0
    bounds = list(edges) + [math.inf]
    for start, stop in zip(bounds[:-1], bounds[1:]):
        window = (t >= start - 1e-12) & (t < stop - 1e-12)
        if not window.any():
            continue
        outside = np.abs(error[window]) > band
        if not outside.any():
            continue
        last = np.flatnonzero(outside)[-1]
        if last == outside.size - 1:
            return math.nan
        worst = max(worst, float(t[window][last + 1] - start))
    return worst


def _rising(flag: np.ndarray) -> np.ndarray:
    """Indices where a 0/1 series turns on (index 0 counts if it starts on)."""
    f = flag.astype(int)
    return np.flatnonzero(np.diff(np.concatenate([[0], f])) == 1)


def split_time(scenario, variant) -> float:
    """The variant's first fault; without faults, the scenario's (inf: no fault at all)."""
    return variant.first_fault_time if variant.faults else scenario.first_fault_time


def joint_metrics(scenario, run, j: int) -> dict:
    """The metrics of joint j in one run (see the module docstring)."""
    res, variant = run.result, run.variant
    split = split_time(scenario, variant)
    t = res.t
    e = res.error[:, j]
    before, after = t < split - 1e-12, t >= split - 1e-12
    out = {"rms_error_before": _rms(e[before]),
           "max_error_before": float(np.abs(e[before]).max(initial=0.0))}
    has_split = math.isfinite(split)
    out["rms_error_after"] = _rms(e[after]) if has_split else None
    out["max_error_after"] = float(np.abs(e[after]).max()) if has_split and after.any() else None
    out["rms_error_settled"] = _rms(e[t >= split + SETTLE - 1e-12]) if has_split else None
    band = max(2.0 * out["max_error_before"], scenario.sensing["q_quantum"])
    out["recovery_band"] = band
    edges = fault_edges(variant, t)
    out["recovery_time"] = recovery_time(t, e, edges, band) if has_split else None

    tick_t = t[:-1]
    f_err = res.f_hat[:-1, j] - res.fault_torque[:, j]
    window = tick_t >= split - 1e-12 if has_split else np.ones_like(tick_t, bool)
    out["fault_estimate_rms_error"] = _rms(f_err[window])
    out["loe_estimate_error"] = float(abs(res.rho_hat[-1, j] - res.loe[-1, j]))

    tau = res.tau[:, j]
    out["peak_torque"] = float(np.abs(tau).max())
    out["rms_torque"] = _rms(tau)
    out["saturation_time"] = float(res.saturated[:, j].sum() * res.dt)
    out.update(_sensor_metrics(scenario, run, j) if variant.loop == "tick" else dict.fromkeys(SENSOR_METRICS))
    return {k: (_num(v) if isinstance(v, float) else v) for k, v in out.items()}


def _sensor_metrics(scenario, run, j: int) -> dict:
    """Detection, isolation and alarms of joint j from the tick's state and diagnostics."""
    res, variant = run.result, run.variant
    tick_t = res.t[:-1]
    mine = [f for f in variant.faults if f.is_sensor and f.model.joint == j]
    t_fault = min((f.model.t0 for f in mine), default=math.inf)
    cnt = {enc: res.state_block("cnt" + enc[0])[1:, j] > 0 for enc in ("primary", "backup")}
    suspect = cnt["primary"] | cnt["backup"] | (res.diag_block("detected")[:, j] > 0.5)
    failed = {enc: res.diag_block("fail" + enc[0])[:, j] > 0.5 for enc in ("primary", "backup")}
    unisolated = res.diag_block("unisolated")[:, j] > 0.5
    out = {"detection_delay": None, "isolation_delay": None, "isolated_encoder": None}
    if mine:
        late = suspect & (tick_t >= t_fault - 1e-12)
        if late.any():
            out["detection_delay"] = float(tick_t[np.argmax(late)] - t_fault)
        faulty = next(f.model.encoder for f in sorted(mine, key=lambda f: f.model.t0))
        first = {enc: (tick_t[_rising(failed[enc])[0]] if failed[enc].any() else math.inf) for enc in failed}
        if first[faulty] >= t_fault - 1e-12 and math.isfinite(first[faulty]):
            out["isolation_delay"] = float(first[faulty] - t_fault)
        latched = [enc for enc in failed if math.isfinite(first[enc]) and first[enc] >= t_fault - 1e-12]
        if latched:
            out["isolated_encoder"] = min(latched, key=lambda enc: first[enc])
    false_alarms = 0
    for enc, flag in failed.items():
        for k in _rising(flag):
            false_alarms += not any(f.model.encoder == enc and f.model.t0 <= tick_t[k] + 1e-12 for f in mine)
    for k in _rising(unisolated):
        false_alarms += not any(f.model.t0 <= tick_t[k] + 1e-12 for f in mine)
    active = res.active_backup[:, j]
    out.update(suspect_time=float(suspect.sum() * res.dt), unisolated=bool(unisolated.any()),
               false_alarms=int(false_alarms), switches=int(np.abs(np.diff(active.astype(int))).sum()),
               active_encoder="backup" if active[-1] else "primary")
    return out


def variant_metrics(scenario, run, joints=None) -> dict:
    """A variant's settings and per-joint metrics (of the joint indices `joints`; default
    all); a diverged run (see scenario.running) has `diverged` true, `divergence` {time,
    joint, reason} and no joint metrics."""
    v = run.variant
    diverged = getattr(run, "diverged", None)
    return {"loop": v.loop, "friction": v.friction, **v.flags, "faults": [f.describe() for f in v.faults],
            "fault_joints": {kind: sorted({f.joint for f in v.faults if f.is_sensor == (kind == "sensor")})
                             for kind in ("actuator", "sensor")},
            "split_time": _num(split_time(scenario, v)), "wall_time_s": round(run.wall_time, 4),
            "diverged": bool(diverged), "divergence": diverged,
            "joints": {} if diverged else {name: joint_metrics(scenario, run, j)
                                           for j, name in enumerate(scenario.joints)
                                           if joints is None or j in joints}}


def compute(scenario, runs, joints=None) -> dict:
    """metrics.json of a scenario: every variant and joint (or only the joint indices
    `joints`: the front panel measures those it shows and those the claims name), and the
    claims checked."""
    out = {"scenario": scenario.name, "title": scenario.title, "file": str(scenario.path),
           "robot": scenario.robot, "duration": scenario.duration, "dt": scenario.dt,
           "focus": [scenario.joints[j] for j in scenario.focus], "paper": scenario.paper,
           "variants": {r.variant.label: variant_metrics(scenario, r, joints) for r in runs}}
    out["claims"] = evaluate_claims(scenario.claims, out, checked=not scenario.modified)
    return out


def evaluate_claims(claims, metrics: dict, checked: bool = True) -> list[dict]:
    """Each claim with its measured `value` and `passed` (None when a variant it names is
    absent, or when not `checked`: the scenario was changed on the command line)."""
    results = []
    variants = metrics["variants"]
    for claim in claims:
        entry = dict(claim)
        names = [claim["variant"]] + ([claim["versus"]] if "versus" in claim else [])
        if not checked:
            results.append({**entry, "value": None, "passed": None,
                            "skipped": "--fault or --compare changed the scenario"})
            continue
        if any(name not in variants for name in names):
            results.append({**entry, "value": None, "passed": None, "skipped": "its variant was not run"})
            continue
        if any(variants[name].get("diverged") for name in names):
            results.append({**entry, "value": None, "passed": False, "diverged": True})
            continue
        value = variants[claim["variant"]]["joints"][claim["joint"]][claim["metric"]]
        if "versus" in claim and value is not None:
            ref = variants[claim["versus"]]["joints"][claim["joint"]][claim["metric"]]
            value = None if ref in (None, 0) else value / ref
        entry["value"] = value
        entry["passed"] = check_claim(claim, value)
        results.append(entry)
    return results


def check_claim(claim: dict, value) -> bool:
    if "never" in claim:
        return (value is None) == claim["never"]
    if "equals" in claim:
        return value == claim["equals"]
    if value is None or isinstance(value, (str, bool)):
        return False
    return ("min" not in claim or value >= claim["min"]) and ("max" not in claim or value <= claim["max"])
