"""PNG plots of a scenario's runs, the paper's quantities, each with the CSV it was drawn from.

Every plot is a stack of panels sharing the time axis (the servo ticks).  A plot is first
built as columns (name -> values), then written to <plot>.csv and drawn from those same
columns, so the CSV beside each PNG is exactly what it shows.  Column names are
`quantity:joint:variant` (or `quantity:joint` for a variant-independent line); see
PLOT_DOC.  Fault onsets are dotted vertical lines.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

PLOT_DOC = {
    "position": "desired vs actual joint position (q_d, q: rad) and the tracking error q - q_d (error_mrad)",
    "torque": "commanded joint torque (tau: N m) against the limits (tau_max, -tau_max)",
    "fault_estimate": "estimated actuator fault f_hat (variants with adapt_f) against the true fault torque "
                      "(fault), N m",
    "residuals": "observer residuals R = y - q_hat per encoder (R_primary, R_backup: rad) against the "
                 "thresholds (threshold, -threshold)",
    "active_sensor": "the encoder that feeds back (active: 0 primary, 1 backup)",
}


@dataclass
class Series:
    column: str
    values: np.ndarray
    label: str | None = None
    style: dict = field(default_factory=dict)


@dataclass
class Panel:
    title: str
    ylabel: str
    series: list = field(default_factory=list)
    step: bool = False


def plot_names(scenario) -> list[str]:
    """The plots a scenario gets: position and torque always; fault_estimate with actuator
    faults; residuals and active_sensor (of the firmware-tick variants) with sensor faults."""
    names = ["position", "torque"]
    if any(not f.is_sensor for v in scenario.variants for f in v.faults):
        names.append("fault_estimate")
    if any(f.is_sensor for v in scenario.variants for f in v.faults):
        names += ["residuals", "active_sensor"]
    return names


def _styles(runs):
    return {r.variant.label: {"color": f"C{k}", "lw": 1.2} for k, r in enumerate(runs)}


def _position(scenario, runs) -> list[Panel]:
    panels, style = [], _styles(runs)
    for j in scenario.focus:
        name = scenario.joints[j]
        desired = Series(f"q_d:{name}", runs[0].result.q_d[:-1, j], "desired",
                         {"color": "k", "ls": "--", "lw": 1.5})
        top = Panel(f"{name}: position", "q [rad]", [desired])
        err = Panel(f"{name}: tracking error", "q - q_d [mrad]")
        for r in runs:
            lab = r.variant.label
            top.series.append(Series(f"q:{name}:{lab}", r.result.q[:-1, j], lab, style[lab]))
            err.series.append(Series(f"error_mrad:{name}:{lab}", 1e3 * r.result.error[:-1, j], lab,
                                     style[lab]))
        panels += [top, err]
    return panels


def _torque(scenario, runs) -> list[Panel]:
    panels, style = [], _styles(runs)
    for j in scenario.focus:
        name, limit = scenario.joints[j], scenario.tau_max[j]
        n = runs[0].result.tau.shape[0]
        p = Panel(f"{name}: commanded torque", "tau [N m]")
        for r in runs:
            lab = r.variant.label
            p.series.append(Series(f"tau:{name}:{lab}", r.result.tau[:, j], lab, style[lab]))
        p.series += [Series(f"tau_max:{name}", np.full(n, limit), "±tau_max", {"color": "grey", "ls": ":"}),
                     Series(f"-tau_max:{name}", np.full(n, -limit), None, {"color": "grey", "ls": ":"})]
        panels.append(p)
    return panels


def _fault_estimate(scenario, runs) -> list[Panel]:
    panels, style = [], _styles(runs)
    joints = sorted({f.model.joint for v in scenario.variants for f in v.faults if not f.is_sensor})
    for j in joints:
        name = scenario.joints[j]
        truth = next(r for r in runs if any(not f.is_sensor and f.model.joint == j for f in r.variant.faults))
        p = Panel(f"{name}: actuator fault estimate", "f [N m]",
                  [Series(f"fault:{name}", truth.result.fault_torque[:, j], "true fault",
                          {"color": "0.6", "lw": 4, "alpha": 0.6})])
        for r in runs:
            if r.variant.flags["adapt_f"]:             # without adaptation f_hat is 0
                lab = r.variant.label
                p.series.append(Series(f"f_hat:{name}:{lab}", r.result.f_hat[:-1, j], lab, style[lab]))
        panels.append(p)
    return panels


def _tick_runs(runs):
    return [r for r in runs if r.variant.loop == "tick"]


def _sensor_joints(scenario) -> list[int]:
    faulted = {f.model.joint for v in scenario.variants for f in v.faults if f.is_sensor}
    return sorted(faulted | set(scenario.focus))


def _residuals(scenario, runs) -> list[Panel]:
    panels, style, chosen = [], _styles(runs), _tick_runs(runs)
    n = runs[0].result.tau.shape[0]
    for j in _sensor_joints(scenario):
        name, thr = scenario.joints[j], scenario.threshold[j]
        for enc, block in (("primary", "Rp"), ("backup", "Rb")):
            p = Panel(f"{name}: residual of the {enc} encoder", "R [rad]")
            for r in chosen:
                lab = r.variant.label
                p.series.append(Series(f"R_{enc}:{name}:{lab}", r.result.diag_block(block)[:, j], lab,
                                       style[lab]))
            p.series += [Series(f"threshold:{name}", np.full(n, thr), f"±{thr:g} threshold",
                                {"color": "r", "ls": "--"}),
                         Series(f"-threshold:{name}", np.full(n, -thr), None, {"color": "r", "ls": "--"})]
            panels.append(p)
    return panels


def _active_sensor(scenario, runs) -> list[Panel]:
    panels, style, chosen = [], _styles(runs), _tick_runs(runs)
    for j in _sensor_joints(scenario):
        name = scenario.joints[j]
        p = Panel(f"{name}: encoder feeding back (0 primary, 1 backup)", "active", step=True)
        for k, r in enumerate(chosen):
            lab = r.variant.label
            p.series.append(Series(f"active:{name}:{lab}", r.result.active_backup[:, j].astype(float), lab,
                                   {**style[lab], "lw": 1.2 + 2.0 * (len(chosen) - 1 - k)}))
        panels.append(p)
    return panels


BUILDERS = {"position": _position, "torque": _torque, "fault_estimate": _fault_estimate,
            "residuals": _residuals, "active_sensor": _active_sensor}


def write_csv(path: Path, t: np.ndarray, columns: dict) -> None:
    """Columns of equal length, with the time first; '%.7g'."""
    names = ["t"] + list(columns)
    data = np.column_stack([t] + [np.asarray(v, dtype=float) for v in columns.values()])
    with open(path, "w", newline="") as fh:
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, fmt="%.7g", delimiter=",")


def read_csv(path: Path) -> dict:
    """A CSV written by write_csv -> {column: values}."""
    with open(path, newline="") as fh:
        names = next(csv.reader(fh))
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, k] for k, name in enumerate(names)}


def _clip_runaway(ax, panel: Panel, factor: float = 20.0) -> None:
    """If one series is > factor x larger than all others (a divergent run), keep the axis on
    the others and mark it "off scale" in the legend; the CSV keeps the full data."""
    peaks = [float(np.nanmax(np.abs(s.values))) if np.isfinite(s.values).any() else 0.0
             for s in panel.series]
    order = np.argsort(peaks)[::-1]
    if len(peaks) < 2 or peaks[order[1]] == 0 or peaks[order[0]] < factor * peaks[order[1]]:
        return
    big = panel.series[order[0]]
    rest = np.concatenate([s.values for s in panel.series if s is not big])
    lo, hi = np.nanmin(rest), np.nanmax(rest)
    pad = 0.1 * (hi - lo) or 1.0
    ax.set_ylim(lo - pad, hi + pad)
    for line in ax.get_lines():
        if line.get_label() == big.label:
            line.set_label(f"{big.label} (off scale)")


def _draw(path: Path, title: str, t: np.ndarray, panels: list[Panel], fault_times) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    height = 1.0 + 2.1 * len(panels)
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, height), sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels):
        for s in panel.series:
            if panel.step:
                ax.step(t, s.values, where="post", label=s.label, **s.style)
            else:
                ax.plot(t, s.values, label=s.label, **s.style)
        for tf in fault_times:
            ax.axvline(tf, color="k", ls=":", lw=0.8)
        ax.set_title(panel.title, fontsize=9, loc="left")
        ax.set_ylabel(panel.ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        _clip_runaway(ax, panel)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), frameon=False)
    axes[-1, 0].set_xlabel("t [s]", fontsize=8)
    fig.suptitle(title, fontsize=10)
    # fixed margins (the legends sit right of the axes): tight_layout would cost another draw
    fig.subplots_adjust(left=0.07, right=0.79, bottom=0.45 / height, top=1 - 0.55 / height, hspace=0.35)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_plots(scenario, runs, out: Path) -> list[Path]:
    """Draw every plot of plot_names(scenario) into out/<plot>.png with out/<plot>.csv."""
    out.mkdir(parents=True, exist_ok=True)
    t = runs[0].result.t[:-1]
    fault_times = sorted({f.model.t0 for f in scenario.faults})
    paths = []
    for name in plot_names(scenario):
        panels = BUILDERS[name](scenario, runs)
        columns = {s.column: s.values for p in panels for s in p.series}
        write_csv(out / f"{name}.csv", t, columns)
        columns = read_csv(out / f"{name}.csv")          # draw what the CSV holds
        for p in panels:
            for s in p.series:
                s.values = columns[s.column]
        png = out / f"{name}.png"
        figure = scenario.paper.get("figure", scenario.name)
        title = f"{figure}: {scenario.title} — {name.replace('_', ' ')}"
        _draw(png, title, columns["t"], panels, fault_times)
        paths.append(png)
    return paths


def trace_columns(scenario, runs) -> dict:
    """Full traces of the focus joints per variant (traces.csv): q_d, q, tau, f_hat, fault and,
    in the tick, the readings, residuals, active encoder and observer velocity."""
    cols = {}
    for j in scenario.focus:
        name = scenario.joints[j]
        cols[f"q_d:{name}"] = runs[0].result.q_d[:-1, j]
        for r in runs:
            res, lab = r.result, r.variant.label
            cols[f"q:{name}:{lab}"] = res.q[:-1, j]
            cols[f"qd:{name}:{lab}"] = res.qd[:-1, j]
            cols[f"tau:{name}:{lab}"] = res.tau[:, j]
            cols[f"f_hat:{name}:{lab}"] = res.f_hat[:-1, j]
            cols[f"fault:{name}:{lab}"] = res.fault_torque[:, j]
            if r.variant.loop == "tick":
                n = res.n
                cols[f"y_primary:{name}:{lab}"] = res.y[:, j]
                cols[f"y_backup:{name}:{lab}"] = res.y[:, n + j]
                cols[f"R_primary:{name}:{lab}"] = res.diag_block("Rp")[:, j]
                cols[f"R_backup:{name}:{lab}"] = res.diag_block("Rb")[:, j]
                cols[f"active:{name}:{lab}"] = res.active_backup[:, j].astype(float)
                cols[f"qd_hat:{name}:{lab}"] = res.velocity_estimate()[:-1, j]
    return cols
