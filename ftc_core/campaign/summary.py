"""summary.json from the rows of runs.parquet, and the markdown table the README shows.

Per configuration:
  - `fault_free`: runs, runs with a false alarm, runs with a healthy encoder latched, diverged
    runs, the tracking RMS (median, 90th percentile) and, per joint, the torque chatter
    (median, 90th percentile, max) and max rho_hat;
  - `classes`: per fault class, over the faulted joint of each run (see `_group`);
  - `table`: the same per fault class x joint x encoder;
  - `split`: per sensor class and joint, the isolable and non-isolable runs and their correct
    isolation;
  - `roc`: for the encoder disagreement |D| and the residual |R|, at each threshold, the
    false-alarm rate (fault-free runs whose peak on any joint exceeds it) and the detection
    rate (visible sensor faults whose peak on the faulted joint after the onset exceeds it),
    from the logged peaks, without re-running;
  - `acceptance`: the figures the sensor-FTC issue is judged by.
`timing` (wall and C time, runs/s) is the only part that depends on the machine.
`sample`: a few columns of the first SAMPLE_RUNS runs of the first configuration (sample()),
so that a test can re-simulate those runs and check that a committed summary (the README's
campaign table) is what the code gives.
"""
from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from ..faults import ACTUATOR, Abrupt
from .spec import fault_classes

ROC_THRESHOLDS = [float(x) for x in np.geomspace(1e-4, 1.0, 41)]
SAMPLE_RUNS = 8
SAMPLE_RUN_COLUMNS = ("run", "fault_class", "joint", "encoder", "diverged", "diverged_no_ftc", "healthy_latched",
                      "false_alarms")
SAMPLE_JOINT_COLUMNS = ("rms_before", "rms_after", "detected", "isolation_correct")    # per joint, in joint order


def _pct(values, q):
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(np.percentile(v, q)) if v else None


def _at(row: dict, metric: str):
    """The faulted joint's metric."""
    return row.get(f"{row['joint']}.{metric}") if row["joint"] else None


def _worst(row: dict, metric: str) -> float:
    """The largest value of a per-joint metric over the joints of a row (joint names from its columns)."""
    return max((v for k, v in row.items() if k.endswith("." + metric) and v is not None), default=0.0)


def _count(rows, test) -> int:
    return sum(1 for r in rows if test(r))


def _within(row: dict, metric: str, bound: float) -> bool:
    """The faulted joint's metric is known and at most bound (None, a value that was not
    finite, is not: a run whose state blew up has no end estimate to count)."""
    value = _at(row, metric)
    return value is not None and value <= bound


def _group(rows: list[dict]) -> dict:
    """Figures of a group of faulty rows, over each row's faulted joint."""
    sensor = [r for r in rows if r["encoder"] is not None]
    visible = [r for r in sensor if _at(r, "visible")]
    out = {
        "runs": len(rows),
        "detected": _count(sensor, lambda r: _at(r, "detected")),
        "isolated_correct": _count(sensor, lambda r: _at(r, "isolation_correct") is True),
        "wrong_encoder": _count(sensor, lambda r: _at(r, "isolation_correct") is False),
        "healthy_latched_runs": _count(rows, lambda r: r["healthy_latched"] > 0),
        "unisolated_runs": _count(sensor, lambda r: _at(r, "unisolated_reports") > 0),
        "diverged": _count(rows, lambda r: r["diverged"]),
        "diverged_no_ftc": _count(rows, lambda r: r["diverged_no_ftc"]),
        "diverged_not_without_ftc": _count(rows, lambda r: r["diverged"] and not r["diverged_no_ftc"]),
        "detection_delay_p50": _pct([_at(r, "detection_delay") for r in sensor], 50),
        "isolation_delay_p50": _pct([_at(r, "isolation_delay") for r in sensor], 50),
        "visible": len(visible),
        "visible_detected": _count(visible, lambda r: _at(r, "detected")),
        "visible_detected_in_time": _count(visible, lambda r: _at(r, "detection_after_visible") is not None
                                           and _at(r, "detection_after_visible") <= 0.02 + 1e-9),
        "detection_after_visible_p50": _pct([_at(r, "detection_after_visible") for r in visible], 50),
        "detection_after_visible_p90": _pct([_at(r, "detection_after_visible") for r in visible], 90),
        "isolable": _count(sensor, lambda r: _at(r, "isolable")),
        "isolable_correct": _count(sensor, lambda r: _at(r, "isolable") and _at(r, "isolation_correct") is True),
        "rms_after_p50": _pct([_at(r, "rms_after") for r in rows], 50),
        "rms_after_p90": _pct([_at(r, "rms_after") for r in rows], 90),
        "rms_after_no_ftc_p90": _pct([_at(r, "rms_after_no_ftc") for r in rows], 90),
        "rms_after_fault_free_p90": _pct([_at(r, "rms_after_fault_free") for r in rows], 90),
        "saturation_time_p90": _pct([_at(r, "saturation_time") for r in rows], 90),
        "f_error_rms_p50": _pct([_at(r, "f_error_rms") for r in rows if r["encoder"] is None], 50),
        "rms_ratio_p50": _pct([_at(r, "rms_after") / _at(r, "rms_after_fault_free") for r in rows
                               if _at(r, "rms_after") is not None and _at(r, "rms_after_fault_free")], 50),
        "saturated_over_0.1s": _count(rows, lambda r: _worst(r, "saturation_time") > 0.1),
        "isolable_isolation_delay_p50": _pct([_at(r, "isolation_delay") for r in sensor if _at(r, "isolable")], 50),
        "reading_error_at_isolation_p50": _pct([_at(r, "reading_error_at_isolation") for r in sensor], 50),
        "reading_error_at_isolation_p90": _pct([_at(r, "reading_error_at_isolation") for r in sensor], 90),
    }
    scaling = {c for c, k in fault_classes().items() if getattr(k, "scales_torque", False)}  # loss of effectiveness
    loe = [r for r in rows if r["fault_class"] in scaling]
    if loe:
        out["rho_error_end_le_0.05"] = _count(loe, lambda r: _within(r, "rho_error_end", 0.05))
        out["rho_error_end_p50"] = _pct([_at(r, "rho_error_end") for r in loe], 50)
        moving = [r for r in loe if r["motion"] != "hold"]
        out["moving_runs"] = len(moving)
        out["moving_rho_error_end_le_0.05"] = _count(moving, lambda r: _within(r, "rho_error_end", 0.05))
    return out


def _fault_free(rows: list[dict], joint_names) -> dict:
    rms = [max((r[f"{j}.rms_before"] or 0.0) for j in joint_names) for r in rows]
    return {"runs": len(rows),
            "false_alarm_runs": _count(rows, lambda r: r["false_alarms"] > 0),
            "false_alarms": sum(r["false_alarms"] for r in rows),
            "healthy_latched_runs": _count(rows, lambda r: r["healthy_latched"] > 0),
            "diverged": _count(rows, lambda r: r["diverged"]),
            "saturated_over_0.1s": _count(rows, lambda r: _worst(r, "saturation_time") > 0.1),
            "worst_joint_rms_p50": _pct(rms, 50), "worst_joint_rms_p90": _pct(rms, 90),
            "joints": {j: {"chatter_p50": _pct([r[f"{j}.chatter"] for r in rows], 50),
                           "chatter_p90": _pct([r[f"{j}.chatter"] for r in rows], 90),
                           "chatter_max": _pct([r[f"{j}.chatter"] for r in rows], 100),
                           "rms_p90": _pct([r[f"{j}.rms_before"] for r in rows], 90),
                           "rho_hat_max": _pct([r[f"{j}.rho_hat_max"] for r in rows], 100)}
                       for j in joint_names}}


def _roc(fault_free: list[dict], faulty: list[dict], joint_names, name: str) -> list[list]:
    quiet = np.array([max(r[f"{j}.peak_{name}_before"] for j in joint_names) for r in fault_free])
    seen = np.array([_at(r, f"peak_{name}_after") for r in faulty
                     if r["encoder"] is not None and _at(r, "visible")], dtype=float)
    out = []
    for thr in ROC_THRESHOLDS:
        fa = float((quiet > thr).mean()) if quiet.size else None
        det = float((seen > thr).mean()) if seen.size else None
        out.append([thr, fa, det])
    return out


def sample(rows: list[dict], campaign) -> list[dict]:
    """The summary's `sample`: runs 0 .. SAMPLE_RUNS - 1 of the first configuration, a few columns."""
    label, names = campaign.configs[0].label, campaign.joint_names
    mine = sorted((r for r in rows if r["config"] == label and r["run"] < SAMPLE_RUNS), key=lambda r: r["run"])
    return [{**{k: r[k] for k in SAMPLE_RUN_COLUMNS},
             **{k: [r[f"{name}.{k}"] for name in names] for k in SAMPLE_JOINT_COLUMNS}} for r in mine]


def summarize(rows: list[dict], campaign) -> dict:
    """The campaign's summary (summary.json) from its rows.

    Parameters
    ----------
    rows : list of dict
        The rows of runs.parquet.
    campaign : Campaign
        The SPEC they were run from.

    Returns
    -------
    dict
        Per configuration: the class tables, the fault-free figures and the ROC curves.
    """
    names = campaign.joint_names
    out = {}
    for config in campaign.configs:
        mine = [r for r in rows if r["config"] == config.label]
        clean = [r for r in mine if r["fault_free"]]
        faulty = [r for r in mine if not r["fault_free"]]
        by_class = defaultdict(list)
        by_cell = defaultdict(list)
        split = defaultdict(list)
        for r in faulty:
            by_class[r["fault_class"]].append(r)
            by_cell[(r["fault_class"], r["joint"], r["encoder"] or "")].append(r)
            if r["encoder"] is not None:
                split[(r["fault_class"], r["joint"])].append(r)
        order = list(fault_classes())
        classes = {c: _group(by_class[c]) for c in order if c in by_class}
        sensor = [r for r in faulty if r["encoder"] is not None]
        visible = [r for r in sensor if _at(r, "visible")]
        out[config.label] = {
            "fault_free": _fault_free(clean, names),
            "classes": classes,
            "table": [{"class": c, "joint": j, "encoder": e or None, **_group(by_cell[(c, j, e)])}
                      for c, j, e in sorted(by_cell, key=lambda k: (order.index(k[0]), names.index(k[1]), k[2]))],
            "split": [{"class": c, "joint": j,
                       "isolable": _count(rs, lambda r: _at(r, "isolable")),
                       "isolable_correct": _count(rs, lambda r: _at(r, "isolable") and _at(r, "isolation_correct")),
                       "not_isolable": _count(rs, lambda r: not _at(r, "isolable")),
                       "not_isolable_unisolated": _count(rs, lambda r: not _at(r, "isolable")
                                                         and _at(r, "unisolated_reports") > 0),
                       "not_isolable_wrong": _count(rs, lambda r: not _at(r, "isolable")
                                                    and _at(r, "isolation_correct") is False)}
                      for (c, j), rs in sorted(split.items(),
                                               key=lambda kv: (order.index(kv[0][0]), names.index(kv[0][1])))],
            "roc": {"D": _roc(clean, faulty, names, "D"), "R": _roc(clean, faulty, names, "R"),
                    "configured_threshold": None if config.threshold is None else list(config.threshold)},
            "acceptance": {
                "runs": len(mine), "fault_free_runs": len(clean),
                "healthy_encoder_latched_runs": _count(mine, lambda r: r["healthy_latched"] > 0),
                "diverged_not_without_ftc": _count(faulty, lambda r: r["diverged"] and not r["diverged_no_ftc"]),
                "false_alarm_runs": _count(clean, lambda r: r["false_alarms"] > 0),
                "visible_sensor_faults": len(visible),
                "visible_detected": _count(visible, lambda r: _at(r, "detected")),
                "visible_detected_within_20ms": _count(
                    visible, lambda r: _at(r, "detection_after_visible") is not None
                    and _at(r, "detection_after_visible") <= 0.02 + 1e-9),
                "isolable_sensor_faults": _count(sensor, lambda r: _at(r, "isolable")),
                "isolable_correct": _count(sensor, lambda r: _at(r, "isolable") and _at(r, "isolation_correct")),
                "classes_p90_rms_worse_with_ftc": sorted(
                    c for c, g in classes.items() if g["rms_after_p90"] is not None
                    and g["rms_after_no_ftc_p90"] is not None and g["rms_after_p90"] > g["rms_after_no_ftc_p90"]),
                "fault_free_chatter_max": max((v["chatter_max"] or 0.0) for v in _fault_free(clean, names)["joints"]
                                              .values()) if clean else None,
            },
        }
    return out


def _pc(part, whole) -> str:
    return f"{100 * part / whole:.0f} %" if whole else "—"


def _mrad(x) -> str:
    return "—" if x is None else f"{1e3 * x:.3g}"


def _ms(x) -> str:
    return "—" if x is None else f"{1e3 * x:.0f}"


def markdown(summary: dict, config: str | None = None) -> str:
    """The per-class table of one configuration (the first by default), for the README."""
    label = config or next(iter(summary["configs"]))
    s = summary["configs"][label]
    lines = [f"Campaign `{summary['campaign']['file']}`, {summary['runs']} runs of {summary['campaign']['duration']:g} s "
             f"(seed {summary['seed']}), configuration `{label}`.",
             "",
             "| fault class | runs | detected | isolated correctly | healthy encoder blamed | diverged (FTC / off) "
             "| visible ≥ 10 mrad: detected ≤ 20 ms | median detection delay [ms] "
             "| p90 RMS after fault [mrad]: FTC / off / fault-free |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for name, g in s["classes"].items():
        sensor = name.startswith("sensor_")
        lines.append(
            f"| {name.replace('_', ' ', 1)} | {g['runs']} | {_pc(g['detected'], g['runs']) if sensor else '—'} "
            f"| {_pc(g['isolated_correct'], g['runs']) if sensor else '—'} | {g['healthy_latched_runs']} "
            f"| {g['diverged']} / {g['diverged_no_ftc']} "
            f"| {(str(g['visible_detected_in_time']) + ' of ' + str(g['visible'])) if sensor else '—'} "
            f"| {_ms(g['detection_delay_p50']) if sensor else '—'} "
            f"| {_mrad(g['rms_after_p90'])} / {_mrad(g['rms_after_no_ftc_p90'])} / {_mrad(g['rms_after_fault_free_p90'])} |")
    ff = s["fault_free"]
    lines.append(f"| fault-free | {ff['runs']} | false alarms in {ff['false_alarm_runs']} runs | — "
                 f"| {ff['healthy_latched_runs']} | {ff['diverged']} / — | — | — "
                 f"| p90 worst joint {_mrad(ff['worst_joint_rms_p90'])} |")
    a = s["acceptance"]
    lines += ["", f"Healthy encoder latched in {a['healthy_encoder_latched_runs']} runs; "
              f"{a['diverged_not_without_ftc']} runs diverge only with FTC; "
              f"{a['visible_detected_within_20ms']} of {a['visible_sensor_faults']} visible sensor faults detected "
              f"within 20 ms of crossing 10 mrad; isolable sensor faults isolated correctly: "
              f"{a['isolable_correct']} of {a['isolable_sensor_faults']}; "
              f"fault-free torque chatter up to {a['fault_free_chatter_max']:.3g} N m."
              if a["fault_free_chatter_max"] is not None else ""]
    return "\n".join(lines) + "\n"


def comparison(summary: dict) -> str:
    """One row per configuration: the acceptance figures side by side, and what the bandwidth
    trades (torque chatter against tracking and the actuator faults' transients). For a
    campaign of several configurations; each has its own per-class table (markdown)."""
    lines = [f"Configurations of `{summary['campaign']['file']}` compared, {summary['runs']} runs (seed {summary['seed']}).",
             "",
             "| configuration | healthy latched / diverged only with FTC / false alarms | visible detected ≤ 20 ms "
             "| isolable isolated correctly | classes worse with FTC at p90 | fault-free chatter, max [N m] "
             "| fault-free p90 worst joint [mrad] | abrupt actuator: median RMS after [mrad], median ratio to fault-free |",
             "|---|---:|---:|---:|---|---:|---:|---:|"]
    for label, s in summary["configs"].items():
        a, ff = s["acceptance"], s["fault_free"]
        abrupt = s["classes"].get(f"{ACTUATOR.type}_{Abrupt.name}", {})
        chatter = "—" if a["fault_free_chatter_max"] is None else f"{a['fault_free_chatter_max']:.3g}"
        ratio = "—" if abrupt.get("rms_ratio_p50") is None else f"{abrupt['rms_ratio_p50']:.3g}"
        worse = ", ".join(c.replace("_", " ", 1) for c in a["classes_p90_rms_worse_with_ftc"]) or "none"
        lines.append(f"| {label} | {a['healthy_encoder_latched_runs']} / {a['diverged_not_without_ftc']} / "
                     f"{a['false_alarm_runs']} | {a['visible_detected_within_20ms']} of {a['visible_sensor_faults']} "
                     f"| {a['isolable_correct']} of {a['isolable_sensor_faults']} | {worse} | {chatter} "
                     f"| {_mrad(ff['worst_joint_rms_p90'])} | {_mrad(abrupt.get('rms_after_p50'))}, {ratio} |")
    return "\n".join(lines) + "\n"
