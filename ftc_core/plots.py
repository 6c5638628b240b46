"""PNG plots of a scenario's runs, the paper's quantities, each with the CSV it was drawn from.

Every plot is a stack of panels sharing the time axis (the servo ticks).  A plot is first
built as columns (name -> values), then written to <plot>.csv and drawn from those same
columns, so the CSV beside each PNG is exactly what it shows.  Column names are
`quantity:joint:variant` (or `quantity:joint` for a variant-independent line); see
PLOT_DOC.

Read like a control engineer's figure: at most MAX_PER_AXIS variants per panel (more are
split over panels), each variant one colour (and dash) in every figure, thresholds and limits
in colours no trace uses, torque as its moving average over the raw trace drawn faint, every
fault edge a labelled dotted line and every isolation instant a labelled dashed one in its
variant's colour, discrete signals on integer axes.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

TORQUE_WINDOW = 0.02          # s: the moving average that shows the torque under its chatter
MAX_PER_AXIS = 3
# Variant colours: tab10 without its red and grey, which mark thresholds and limits.
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf")
DASHES = ("-", "--", "-.", ":")
THRESHOLD = {"color": "#d62728", "ls": "--", "lw": 1.0}
LIMIT = {"color": "0.55", "ls": "-", "lw": 0.9}
PLOT_DOC = {
    "position": "desired vs actual joint position (q_d, q: rad) and the tracking error q - q_d (error_mrad)",
    "torque": f"commanded joint torque (tau: N m, drawn faint) and its {1e3 * TORQUE_WINDOW:g} ms moving "
              "average (tau_mean) against the limits (tau_max, -tau_max)",
    "fault_estimate": "estimated actuator fault f_hat (variants with adapt_f) against the true fault torque "
                      "(fault), N m",
    "residuals": "observer residuals R = y - q_hat per encoder (R_primary, R_backup: rad) against the "
                 "thresholds (threshold, -threshold)",
    "isolation": "the signals that isolate a drift: the encoder disagreement D = y_primary - y_backup "
                 "(rad, against thr_disagree, -thr_disagree) and each observer's output injection eta "
                 "(eta_primary, eta_backup: each observer's d - baseline, rad/s², against thr_injection, the blame gap)",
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
    integer: tuple = ()          # a discrete signal: the names of its values 0, 1, ...
    marks: list = field(default_factory=list)   # runs whose isolation instants are marked
    joint: int | None = None     # ... on this joint


def plot_names(scenario) -> list[str]:
    """The plots a scenario gets: position and torque always; fault_estimate with actuator
    faults; residuals, isolation and active_sensor (of the firmware-tick variants) with sensor
    faults."""
    names = ["position", "torque"]
    if any(not f.is_sensor for v in scenario.variants for f in v.faults):
        names.append("fault_estimate")
    if any(f.is_sensor for v in scenario.variants for f in v.faults):
        names += ["residuals", "isolation", "active_sensor"]
    return names


def variant_style(k: int) -> dict:
    """The k-th variant's line style: its colour and dash, the same in every figure."""
    return {"color": PALETTE[k % len(PALETTE)], "ls": DASHES[(k // len(PALETTE)) % len(DASHES)], "lw": 1.2}


def _styles(runs):
    return {r.variant.label: variant_style(k) for k, r in enumerate(runs)}


def _groups(runs) -> list[list]:
    """runs in groups of at most MAX_PER_AXIS, as even as possible (7 -> 3, 2, 2)."""
    count = -(-len(runs) // MAX_PER_AXIS)
    return [list(g) for g in np.array_split(np.array(runs, dtype=object), count)] if runs else [[]]


def _part(title: str, k: int, groups) -> str:
    return title if len(groups) == 1 else f"{title} ({k + 1}/{len(groups)})"


def _position(scenario, runs) -> list[Panel]:
    panels, style, groups = [], _styles(runs), _groups(runs)
    for j in scenario.focus:
        name = scenario.joints[j]
        desired = Series(f"q_d:{name}", runs[0].result.q_d[:-1, j], "desired",
                         {"color": "k", "ls": "--", "lw": 1.5})
        for k, group in enumerate(groups):
            top = Panel(_part(f"{name}: position", k, groups), "q [rad]", [desired])
            err = Panel(_part(f"{name}: tracking error", k, groups), "q - q_d [mrad]")
            for r in group:
                lab = r.variant.label
                top.series.append(Series(f"q:{name}:{lab}", r.result.q[:-1, j], lab, style[lab]))
                err.series.append(Series(f"error_mrad:{name}:{lab}", 1e3 * r.result.error[:-1, j], lab,
                                         style[lab]))
            panels += [top, err]
    return panels


def moving_average(x: np.ndarray, ticks: int) -> np.ndarray:
    """Centred moving average over `ticks` samples (shorter windows at the ends)."""
    if ticks <= 1:
        return x.astype(float)
    kernel = np.ones(ticks)
    return np.convolve(x, kernel, mode="same") / np.convolve(np.ones_like(x, dtype=float), kernel, mode="same")


def _torque(scenario, runs) -> list[Panel]:
    panels, style, groups = [], _styles(runs), _groups(runs)
    ticks = max(1, int(round(TORQUE_WINDOW / scenario.dt)))
    for j in scenario.focus:
        name, limit = scenario.joints[j], scenario.tau_max[j]
        n = runs[0].result.tau.shape[0]
        for k, group in enumerate(groups):
            p = Panel(_part(f"{name}: commanded torque ({1e3 * TORQUE_WINDOW:g} ms mean; raw faint)", k, groups),
                      "tau [N m]")
            for r in group:
                lab = r.variant.label
                raw = r.result.tau[:, j]
                p.series.append(Series(f"tau:{name}:{lab}", raw, None, {**style[lab], "lw": 0.5, "alpha": 0.25}))
                p.series.append(Series(f"tau_mean:{name}:{lab}", moving_average(raw, ticks), lab, style[lab]))
            p.series += [Series(f"tau_max:{name}", np.full(n, limit), "±tau_max", LIMIT),
                         Series(f"-tau_max:{name}", np.full(n, -limit), None, LIMIT)]
            panels.append(p)
    return panels


def _fault_estimate(scenario, runs) -> list[Panel]:
    panels, style = [], _styles(runs)
    joints = sorted({f.model.joint for v in scenario.variants for f in v.faults if not f.is_sensor})
    for j in joints:
        name = scenario.joints[j]
        truth = next(r for r in runs if any(not f.is_sensor and f.model.joint == j for f in r.variant.faults))
        adapting = [r for r in runs if r.variant.flags["adapt_f"]]        # without adaptation f_hat is 0
        groups = _groups(adapting)
        for k, group in enumerate(groups):
            p = Panel(_part(f"{name}: actuator fault estimate", k, groups), "f [N m]",
                      [Series(f"fault:{name}", truth.result.fault_torque[:, j], "true fault",
                              {"color": "0.6", "lw": 4, "alpha": 0.6})])
            for r in group:
                lab = r.variant.label
                p.series.append(Series(f"f_hat:{name}:{lab}", r.result.f_hat[:-1, j], lab, style[lab]))
            panels.append(p)
    return panels


def _tick_runs(runs):
    return [r for r in runs if r.variant.loop == "tick" and not getattr(r, "diverged", None)]


def _sensor_joints(scenario) -> list[int]:
    faulted = {f.model.joint for v in scenario.variants for f in v.faults if f.is_sensor}
    return sorted(faulted | set(scenario.focus))


def _relevant(runs, j: int) -> list:
    """The tick runs worth showing for joint j's encoders: those with a sensor fault on j and the
    fault-free ones (all tick runs if no run faults j's encoders)."""
    tick = _tick_runs(runs)
    mine = [r for r in tick if any(f.is_sensor and f.model.joint == j for f in r.variant.faults)]
    return [r for r in tick if r in mine or not r.variant.faults] if mine else tick


def _sensor_panels(scenario, runs, signals) -> list[Panel]:
    """Per sensor joint and group of relevant runs, one panel per (title, ylabel, column, values
    of a run, threshold column, threshold of a run) in signals."""
    panels, style = [], _styles(runs)
    n = runs[0].result.tau.shape[0]
    for j in _sensor_joints(scenario):
        name = scenario.joints[j]
        groups = _groups(_relevant(runs, j))
        for k, group in enumerate(groups):
            for title, ylabel, column, values, thr_column, threshold in signals:
                p = Panel(_part(f"{name}: {title}", k, groups), ylabel)
                for r in group:
                    lab = r.variant.label
                    p.series.append(Series(f"{column}:{name}:{lab}", values(r, j), lab, style[lab]))
                    p.marks.append(r)
                if group:
                    thr = threshold(group[0], j)
                    p.series += [Series(f"{thr_column}:{name}", np.full(n, thr), f"±{thr:.3g} threshold", THRESHOLD),
                                 Series(f"-{thr_column}:{name}", np.full(n, -thr), None, THRESHOLD)]
                p.joint = j
                panels.append(p)
    return panels


def _residuals(scenario, runs) -> list[Panel]:
    residual = lambda r, j: float(r.params.thr_residual[j])
    return _sensor_panels(scenario, runs, [
        (f"residual of the {enc} encoder", "R [rad]", f"R_{enc}",
         (lambda block: lambda r, j: r.result.diag_block(block)[:, j])(block), "threshold", residual)
        for enc, block in (("primary", "Rp"), ("backup", "Rb"))])


def _isolation(scenario, runs) -> list[Panel]:
    injection = lambda r, j: float(r.params.thr_injection[j])
    return _sensor_panels(scenario, runs, [
        ("encoder disagreement D = y_primary - y_backup", "D [rad]", "D",
         lambda r, j: r.result.diag_block("D")[:, j], "thr_disagree", lambda r, j: float(r.params.thr_disagree[j]))] + [
        (f"output injection eta of the {enc} observer", "eta [rad/s²]", f"eta_{enc}",
         (lambda block: lambda r, j: r.result.diag_block(block)[:, j])(block), "thr_injection", injection)
        for enc, block in (("primary", "etap"), ("backup", "etab"))])


def _active_sensor(scenario, runs) -> list[Panel]:
    panels, style = [], _styles(runs)
    for j in _sensor_joints(scenario):
        name = scenario.joints[j]
        chosen = _relevant(runs, j)
        groups = _groups(chosen)
        for g, group in enumerate(groups):
            p = Panel(_part(f"{name}: encoder feeding back", g, groups), "active", step=True, integer=("primary", "backup"))
            for k, r in enumerate(group):
                lab = r.variant.label
                p.series.append(Series(f"active:{name}:{lab}", r.result.active_backup[:, j].astype(float), lab,
                                       {**style[lab], "lw": 1.2 + 2.0 * (len(group) - 1 - k)}))
                p.marks.append(r)
            p.joint = j
            panels.append(p)
    return panels


BUILDERS = {"position": _position, "torque": _torque, "fault_estimate": _fault_estimate,
            "residuals": _residuals, "isolation": _isolation, "active_sensor": _active_sensor}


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


def isolation_instants(run, j: int) -> list[tuple[float, str]]:
    """(time, encoder) at which the tick latched joint j's encoder failed, first per encoder."""
    res, out = run.result, []
    for enc, block in (("primary", "failp"), ("backup", "failb")):
        failed = res.diag_block(block)[:, j] > 0.5
        if failed.any():
            out.append((float(res.t[int(np.argmax(failed))]), enc))
    return out


def fault_edges(variants, t: np.ndarray) -> list[tuple[float, str]]:
    """(time, 'on' | 'off') of every switch of every fault these variants inject."""
    return sorted({(te, "on" if on else "off") for f in {f for v in variants for f in v.faults}
                   for te, on in f.edges(t)})


def _panel_edges(panel: Panel, variants: dict, t: np.ndarray) -> list[tuple[float, str]]:
    """The fault edges of the variants a panel draws (its columns are quantity:joint:variant)."""
    labels = {s.column.split(":", 2)[2] for s in panel.series if s.column.count(":") >= 2}
    return fault_edges([variants[label] for label in labels if label in variants], t)


def _draw(path: Path, title: str, t: np.ndarray, panels: list[Panel], variants: dict, styles) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.transforms import blended_transform_factory

    height = 1.0 + 2.1 * len(panels)
    fig, axes = plt.subplots(len(panels), 1, figsize=(11, height), sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels):
        for s in panel.series:
            if panel.step:
                ax.step(t, s.values, where="post", label=s.label, **s.style)
            else:
                ax.plot(t, s.values, label=s.label, **s.style)
        labelled = -np.inf
        for k, (te, kind) in enumerate(_panel_edges(panel, variants, t)):
            ax.axvline(te, color="k", ls=":", lw=0.8, label="fault edge" if k == 0 else None)
            if te - labelled >= 0.015 * (t[-1] - t[0]):         # labels that do not overlap
                labelled = te
                ax.text(te, 1.0, f" fault {kind} ", transform=blended_transform_factory(ax.transData, ax.transAxes),
                        rotation=90, fontsize=6, va="top", ha="right", color="k")
        for r in panel.marks:
            for te, enc in isolation_instants(r, panel.joint):
                ax.axvline(te, lw=1.0, ls="--", color=styles[r.variant.label]["color"],
                           label=f"{enc} isolated ({r.variant.label})")
        if panel.integer:
            ax.set_yticks(range(len(panel.integer)), panel.integer)
            ax.set_ylim(-0.3, len(panel.integer) - 0.7)
        ax.set_title(panel.title, fontsize=9, loc="left")
        ax.set_ylabel(panel.ylabel, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        _clip_runaway(ax, panel)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.005, 1.0), frameon=False)
    axes[-1, 0].set_xlabel("t [s]", fontsize=8)
    fig.suptitle(title, fontsize=10, y=1 - 0.12 / height)
    # fixed margins (the legends sit right of the axes): tight_layout would cost another draw
    fig.subplots_adjust(left=0.07, right=0.76, bottom=0.45 / height, top=1 - 0.7 / height, hspace=0.4)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_plots(scenario, runs, out: Path) -> list[Path]:
    """Draw every plot of plot_names(scenario) into out/<plot>.png with out/<plot>.csv."""
    out.mkdir(parents=True, exist_ok=True)
    t = runs[0].result.t[:-1]
    variants = {r.variant.label: r.variant for r in runs}
    styles = _styles(runs)
    paths = []
    for name in plot_names(scenario):
        panels = [p for p in BUILDERS[name](scenario, runs) if p.series]
        if not panels:
            continue
        columns = {s.column: s.values for p in panels for s in p.series}
        write_csv(out / f"{name}.csv", t, columns)
        columns = read_csv(out / f"{name}.csv")          # draw what the CSV holds
        for p in panels:
            for s in p.series:
                s.values = columns[s.column]
        png = out / f"{name}.png"
        figure = scenario.paper.get("figure", scenario.name)
        title = f"{figure}: {scenario.title} — {name.replace('_', ' ')}"
        _draw(png, title, columns["t"], panels, variants, styles)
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
