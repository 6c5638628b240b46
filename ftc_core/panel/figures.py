"""The panel's four figures (Plotly) of one run of a set-up, every variant overlaid.

position   per focus joint: q against q_d, and the tracking error q - q_d
torque     per focus joint: the commanded torque's range in each time bin (a light band: the
           chatter) and its mean in the bin (the line), against ±tau_max
estimates  per focus joint: f_hat against the true additive fault, rho_hat against the true
           loss of effectiveness
sensors    per focus joint, firmware-tick variants: the residuals R = y - q_hat of both
           encoders, the disagreement D = y_primary - y_backup, the injection residuals eta,
           each against its threshold, and the encoder that feeds back

Every figure marks each fault edge (dotted black, metrics.fault_edges) and each isolation
instant (dashed, in the variant's colour: an encoder latched failed).  A 12 s run has 12 000
ticks; each trace is reduced to the minimum and maximum of each of at most BINS time bins, so
spikes and chatter stay visible at a fraction of the points.
"""
from __future__ import annotations

import base64

import numpy as np

from .. import metrics

BINS = 400
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
          "#bcbd22", "#17becf")
FIGURES = ("position", "torque", "estimates", "sensors")
ROW_HEIGHT = 190     # px per panel
GAP = 70             # px between panels (their titles)


def _blocks(y: np.ndarray, size: int) -> np.ndarray:
    """y as rows of `size` samples, the last row padded with its own last value (which
    changes neither its minimum nor where argmin/argmax first find it)."""
    rows = -(-len(y) // size)
    padded = np.empty(rows * size)
    padded[:len(y)] = y
    padded[len(y):] = y[-1]
    return padded.reshape(rows, size)


def envelope(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to each time bin's minimum and maximum, in time order.  A bin with an
    invalid (NaN) sample also gets a NaN: a gap in the line, as in the full trace."""
    y = np.asarray(y, dtype=float)
    if len(y) <= 2 * BINS:
        return t, y
    size = -(-len(y) // BINS)
    invalid = np.isnan(y)
    gaps = bool(invalid.any())
    if gaps:
        low = _blocks(np.where(invalid, np.inf, y), size).argmin(axis=1)
        high = _blocks(np.where(invalid, -np.inf, y), size).argmax(axis=1)
    else:
        rows = _blocks(y, size)
        low, high = rows.argmin(axis=1), rows.argmax(axis=1)
    start = size * np.arange(len(low))
    points = np.column_stack([start + np.minimum(low, high), start + np.maximum(low, high)])
    if not gaps:
        return t[points.ravel()], y[points.ravel()]
    end = np.minimum(start + size - 1, len(y) - 1)
    gap = _blocks(invalid.astype(float), size).any(axis=1)
    points = np.column_stack([points, end])
    values = y[points]
    values[:, 2] = np.nan
    keep = np.column_stack([np.ones((len(low), 2), bool), gap]).ravel()
    return t[points.ravel()[keep]], values.ravel()[keep]


def band(t: np.ndarray, y: np.ndarray):
    """Per time bin: its mid time, minimum, maximum and mean."""
    edges = np.linspace(0, len(y), min(len(y), BINS) + 1).astype(int)
    mid = t[(edges[:-1] + edges[1:] - 1) // 2]
    return (mid, np.minimum.reduceat(y, edges[:-1]), np.maximum.reduceat(y, edges[:-1]),
            np.add.reduceat(y, edges[:-1]) / np.diff(edges))


def typed(values) -> dict:
    """A Plotly typed array (float32, base64): a quarter of the JSON text of the numbers."""
    return {"dtype": "f4", "bdata": base64.b64encode(np.asarray(values, "<f4").tobytes()).decode()}


def _color(k: int) -> str:
    return COLORS[k % len(COLORS)]


def _rgba(color: str, alpha: float) -> str:
    r, g, b = (int(color[i:i + 2], 16) for i in (1, 3, 5))
    return f"rgba({r},{g},{b},{alpha})"


class _Figure:
    """A stack of panels sharing the time axis, as a Plotly figure dict (no per-trace
    validation: a figure of 50 traces is built in milliseconds); legend entries once per group."""

    def __init__(self, titles: list[str], ylabels: list[str]):
        self.rows = len(titles)
        self.height = 90 + (ROW_HEIGHT + GAP) * self.rows
        self.data: list[dict] = []
        self.layout: dict = {"annotations": []}
        unit = 1.0 / self.rows
        gap = GAP / (self.height - 90)
        for row, (title, label) in enumerate(zip(titles, ylabels), 1):
            top = 1.0 - (row - 1) * unit
            bottom = top - unit + gap
            axis = "" if row == 1 else str(row)
            self.layout[f"yaxis{axis}"] = {"domain": [bottom, top], "title": {"text": label}, "anchor": f"x{axis}"}
            # one shared time axis: its numbers and title under the bottom panel only
            self.layout[f"xaxis{axis}"] = {"anchor": f"y{axis}", **({"matches": "x"} if row > 1 else {}),
                                           **({"title": {"text": "t [s]"}} if row == self.rows
                                              else {"showticklabels": False})}
            self.layout["annotations"].append({"text": title, "x": 0, "xref": "paper", "xanchor": "left",
                                               "y": top, "yref": "paper", "yanchor": "bottom", "showarrow": False,
                                               "font": {"size": 12}})
        self.shown: set = set()
        self.shapes: list[dict] = []

    def trace(self, row: int, trace: dict, group: str | None):
        axis = "" if row == 1 else str(row)
        self.data.append({"type": "scatter", "mode": "lines", "xaxis": f"x{axis}", "yaxis": f"y{axis}",
                          "legendgroup": group, "showlegend": group is not None and group not in self.shown,
                          **trace})
        if group is not None:
            self.shown.add(group)

    def line(self, row: int, t, y, name: str, color: str, *, dash=None, width=1.3, step=False,
             group: str | None = None, raw=False):
        ts, ys = (t, y) if raw else envelope(t, y)
        self.trace(row, {"x": typed(ts), "y": typed(ys), "name": name,
                         "line": {"color": color, "dash": dash, "width": width, "shape": "hv" if step else "linear"}},
                   group or name)

    def limits(self, row: int, value: float, name: str, color: str = "#888"):
        """±value as dotted lines across the panel (shapes: no trace to draw per point)."""
        axis = "" if row == 1 else str(row)
        for sign in (1, -1):
            self.shapes.append({"type": "line", "xref": f"x{axis} domain", "yref": f"y{axis}", "x0": 0, "x1": 1,
                                "y0": sign * value, "y1": sign * value,
                                "line": {"color": color, "dash": "dot", "width": 1}})
        if name not in self.shown:      # its legend entry
            self.trace(row, {"x": [None], "y": [None], "name": name, "line": {"color": color, "dash": "dot",
                                                                              "width": 1}}, name)

    def note(self, text: str):
        self.layout["annotations"].append({"text": text, "xref": "paper", "yref": "paper", "x": 0.5, "y": 0.5,
                                           "showarrow": False})

    def finish(self, marks: list[tuple[float, str, str]], token: str, title: str) -> dict:
        shapes = self.shapes + [{"type": "line", "xref": "x", "yref": "paper", "x0": x, "x1": x, "y0": 0,
                                 "y1": 1, "line": {"color": color, "dash": dash, "width": 1}} for x, color, dash in marks]
        self.layout.update(shapes=shapes, height=self.height, margin={"l": 60, "r": 10, "t": 60, "b": 40},
                           title={"text": f"{title}  <span style='font-size:11px;color:#555'>dotted black: fault edges;"
                                               " dashed: an encoder isolated (the variant's colour)</span>",
                                  "font": {"size": 14}}, meta=token, plot_bgcolor="white",
                           legend={"x": 1.01, "y": 1, "font": {"size": 11}}, uirevision=title)
        for key, axis in self.layout.items():
            if key.startswith(("xaxis", "yaxis")):
                # "allow": Plotly would otherwise measure every tick label to hide those past the div
                axis.update(gridcolor="#e5e5e5", zerolinecolor="#bbb", linecolor="#888", ticklabeloverflow="allow")
        return {"data": self.data, "layout": self.layout}


def marks(outcome) -> list[tuple[float, str, str]]:
    """(time, colour, dash) of every fault edge and every isolation instant."""
    runs = outcome.runs
    t = runs[0].result.t[:-1]
    edges = sorted({float(e) for r in runs for e in metrics.fault_edges(r.variant, t)})
    out = [(e, "black", "dot") for e in edges]
    for k, r in enumerate(runs):
        if r.variant.loop != "tick":
            continue
        for block in ("failp", "failb"):
            failed = r.result.diag_block(block) > 0.5
            for j in range(failed.shape[1]):
                if failed[:, j].any():
                    out.append((float(t[np.argmax(failed[:, j])]), _color(k), "dash"))
    return out


def _names(outcome):
    sc = outcome.scenario
    return sc, [sc.joints[j] for j in sc.focus]


def position(outcome, marked: list, token: str) -> dict:
    sc, names = _names(outcome)
    f = _Figure([p for n in names for p in (f"{n}: position", f"{n}: tracking error")],
                [p for _ in names for p in ("q [rad]", "q - q_d [mrad]")])
    for i, j in enumerate(sc.focus):
        t = outcome.runs[0].result.t
        f.line(2 * i + 1, t, outcome.runs[0].result.q_d[:, j], "reference q_d", "black", dash="dash", width=1.6)
        for k, r in enumerate(outcome.runs):
            f.line(2 * i + 1, t, r.result.q[:, j], r.variant.label, _color(k))
            f.line(2 * i + 2, t, 1e3 * r.result.error[:, j], r.variant.label, _color(k))
    return f.finish(marked, token, "Position and tracking error")


def torque(outcome, marked: list, token: str) -> dict:
    sc, names = _names(outcome)
    f = _Figure([f"{n}: commanded torque (band: range in each bin, line: its mean)" for n in names],
                ["tau [N m]"] * len(names))
    for i, j in enumerate(sc.focus):
        t = outcome.runs[0].result.t[:-1]
        for k, r in enumerate(outcome.runs):
            mid, lo, hi, mean = band(t, r.result.tau[:, j])
            color, label = _color(k), r.variant.label
            f.trace(i + 1, {"x": typed(np.concatenate([mid, mid[::-1]])), "y": typed(np.concatenate([lo, hi[::-1]])),
                            "line": {"width": 0}, "fill": "toself", "fillcolor": _rgba(color, 0.18),
                            "hoverinfo": "skip", "showlegend": False}, None)
            f.line(i + 1, mid, mean, label, color, raw=True)
        f.limits(i + 1, float(sc.tau_max[j]), "±tau_max")
    return f.finish(marked, token, "Torque")


def estimates(outcome, marked: list, token: str) -> dict:
    sc, names = _names(outcome)
    f = _Figure([p for n in names for p in (f"{n}: additive fault f_hat vs true", f"{n}: loss of effectiveness "
                                            "rho_hat vs true")],
                [p for _ in names for p in ("f [N m]", "rho")])
    for i, j in enumerate(sc.focus):
        t = outcome.runs[0].result.t
        faulty = next((r for r in outcome.runs if r.variant.faults), outcome.runs[0])
        f.line(2 * i + 1, t[:-1], faulty.result.fault_torque[:, j], f"true ({faulty.variant.label})", "#999",
               width=4, group="true fault")
        f.line(2 * i + 2, t[:-1], faulty.result.loe[:, j], f"true ({faulty.variant.label})", "#999", width=4,
               group="true fault")
        for k, r in enumerate(outcome.runs):
            f.line(2 * i + 1, t, r.result.f_hat[:, j], r.variant.label, _color(k))
            f.line(2 * i + 2, t, r.result.rho_hat[:, j], r.variant.label, _color(k))
    return f.finish(marked, token, "Fault estimates")


def sensors(outcome, marked: list, token: str) -> dict:
    sc, names = _names(outcome)
    ticks = [(k, r) for k, r in enumerate(outcome.runs) if r.variant.loop == "tick"]
    rows = ("residuals R = y - q_hat (solid primary, dotted backup)", "disagreement D = y_primary - y_backup",
            "injection residuals eta (solid primary, dotted backup)", "encoder feeding back (0 primary, 1 backup)")
    f = _Figure([f"{n}: {r}" for n in names for r in rows], [y for _ in names for y in ("R [rad]", "D [rad]",
                                                                                       "eta [rad/s^2]", "active")])
    if not ticks:
        f.note("no firmware-tick variant (loop = 'tick'): no encoders, no residuals")
        return f.finish(marked, token, "Sensor FTC")
    params = ticks[0][1].params
    t = outcome.runs[0].result.t[:-1]
    for i, j in enumerate(sc.focus):
        base = 4 * i
        for k, r in ticks:
            res, label, color = r.result, r.variant.label, _color(k)
            f.line(base + 1, t, res.diag_block("Rp")[:, j], label, color)
            f.line(base + 1, t, res.diag_block("Rb")[:, j], label, color, dash="dot")
            f.line(base + 2, t, res.diag_block("D")[:, j], label, color)
            f.line(base + 3, t, res.diag_block("etap")[:, j], label, color)
            f.line(base + 3, t, res.diag_block("etab")[:, j], label, color, dash="dot")
            f.line(base + 4, t, res.active_backup[:, j].astype(float), label, color, step=True,
                   width=1.3 + 2.0 * (len(ticks) - 1 - ticks.index((k, r))))
        f.limits(base + 1, float(params.thr_residual[j]), "thr_residual", "red")
        f.limits(base + 2, float(params.thr_disagree[j]), "thr_disagree", "red")
        f.limits(base + 3, float(params.thr_injection[j]), "thr_injection", "#c44")
    return f.finish(marked, token, "Sensor FTC: residuals, thresholds and the active encoder")


BUILDERS = {"position": position, "torque": torque, "estimates": estimates, "sensors": sensors}


def all_figures(outcome, token: str) -> dict[str, dict]:
    """The FIGURES of a run; token: the run's, in each figure's layout.meta."""
    marked = marks(outcome)
    return {name: BUILDERS[name](outcome, marked, token) for name in FIGURES}
