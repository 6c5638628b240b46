"""DIR/report.html: self-contained (inline SVG, no scripts, no external files).

Per configuration: the per-class table; the fault class x joint x encoder table; the
isolable / non-isolable split; histograms of the detection delay, the detection time after
the reading crossed 10 mrad, the isolation delay and the tracking degradation (post-fault
RMS over the fault-free twin's); and the ROC curves of the disagreement and residual tests.
"""
from __future__ import annotations

import html
import math

import numpy as np

from .summary import _at, _mrad, _ms, comparison, markdown

W, H, PAD = 360, 200, 36


def _svg(body: str, title: str) -> str:
    return (f'<figure><svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
            f'viewBox="0 0 {W} {H}" font-size="10" font-family="sans-serif">{body}</svg>'
            f"<figcaption>{html.escape(title)}</figcaption></figure>")


def _axes(xlabel: str, ylabel: str, xticks, yticks) -> str:
    parts = [f'<line x1="{PAD}" y1="{H - PAD}" x2="{W - 8}" y2="{H - PAD}" stroke="#000"/>',
             f'<line x1="{PAD}" y1="8" x2="{PAD}" y2="{H - PAD}" stroke="#000"/>',
             f'<text x="{(W + PAD) / 2}" y="{H - 6}" text-anchor="middle">{html.escape(xlabel)}</text>',
             f'<text x="10" y="{H / 2}" transform="rotate(-90 10 {H / 2})" text-anchor="middle">'
             f"{html.escape(ylabel)}</text>"]
    for x, label in xticks:
        parts.append(f'<text x="{x:.1f}" y="{H - PAD + 12}" text-anchor="middle">{html.escape(label)}</text>')
    for y, label in yticks:
        parts.append(f'<text x="{PAD - 3}" y="{y + 3:.1f}" text-anchor="end">{html.escape(label)}</text>')
    return "".join(parts)


def histogram(values, title: str, unit_scale: float, xlabel: str, bins: int = 30, log: bool = False) -> str:
    v = np.array([x for x in values if x is not None and math.isfinite(x)], dtype=float) * unit_scale
    if log:
        v = np.log10(v[v > 0]) if v.size else v
    if not v.size:
        return f"<p>{html.escape(title)}: no values.</p>"
    lo, hi = float(v.min()), float(v.max())
    if hi <= lo:
        hi = lo + 1.0
    counts, edges = np.histogram(v, bins=bins, range=(lo, hi))
    top = max(int(counts.max()), 1)
    xw, yh = W - 8 - PAD, H - PAD - 8
    bars = []
    for c, e0 in zip(counts, edges[:-1]):
        x = PAD + (e0 - lo) / (hi - lo) * xw
        h = c / top * yh
        bars.append(f'<rect x="{x:.1f}" y="{H - PAD - h:.1f}" width="{xw / bins - 1:.1f}" height="{h:.1f}" '
                    f'fill="#4472c4"/>')
    fmt = (lambda e: f"{10 ** e:.3g}") if log else (lambda e: f"{e:.3g}")
    xticks = [(PAD + k / 4 * xw, fmt(lo + k / 4 * (hi - lo))) for k in range(5)]
    yticks = [(H - PAD - yh, str(top)), (H - PAD, "0")]
    p50 = float(np.median(v))
    caption = f"{title} (n = {v.size}, median {fmt(p50)})"
    return _svg("".join(bars) + _axes(xlabel, "runs", xticks, yticks), caption)


def roc_curve(roc: dict, title: str) -> str:
    xw, yh = W - 8 - PAD, H - PAD - 8
    colours = {"D": "#c00000", "R": "#4472c4"}
    parts = []
    for name, points in roc.items():
        if name not in colours:
            continue
        pts = [(fa, det) for _, fa, det in points if fa is not None and det is not None]
        if not pts:
            continue
        path = " ".join(f"{PAD + fa * xw:.1f},{H - PAD - det * yh:.1f}" for fa, det in pts)
        parts.append(f'<polyline points="{path}" fill="none" stroke="{colours[name]}" stroke-width="1.5"/>')
        parts.append(f'<text x="{W - 60}" y="{H - PAD - 10 - 12 * list(colours).index(name)}" '
                     f'fill="{colours[name]}">{"|D| disagreement" if name == "D" else "|R| residual"}</text>')
    if not parts:
        return f"<p>{html.escape(title)}: needs fault-free and visible sensor-fault runs.</p>"
    ticks = [(PAD + k / 4 * xw, f"{k / 4:.2g}") for k in range(5)]
    yticks = [(H - PAD - k / 4 * yh, f"{k / 4:.2g}") for k in range(5)]
    return _svg("".join(parts) + _axes("false-alarm rate (fault-free runs)", "detection rate", ticks, yticks), title)


def _table(headers, rows) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _markdown_table(md: str) -> str:
    lines = [l for l in md.splitlines() if l.startswith("|")]
    rows = [[c.strip() for c in l.strip("|").split("|")] for l in lines]
    text = "".join(f"<p>{html.escape(l)}</p>" for l in md.splitlines() if l and not l.startswith("|"))
    return text + _table(rows[0], rows[2:])


def _config_html(label: str, s: dict, rows: list[dict], summary: dict) -> str:
    parts = [f"<h2>Configuration {html.escape(label)}</h2>", _markdown_table(markdown(summary, label))]
    parts.append("<h3>Per fault class, joint and encoder</h3>")
    parts.append(_table(
        ["class", "joint", "encoder", "runs", "detected", "isolated correctly", "wrong encoder", "unisolated",
         "isolable", "diverged (FTC / off)", "median detection [ms]", "median isolation [ms]",
         "p90 RMS after [mrad]: FTC / off / fault-free"],
        [[c["class"], c["joint"], c["encoder"] or "—", c["runs"], c["detected"], c["isolated_correct"],
          c["wrong_encoder"], c["unisolated_runs"], c["isolable"], f"{c['diverged']} / {c['diverged_no_ftc']}",
          _ms(c["detection_delay_p50"]), _ms(c["isolation_delay_p50"]),
          f"{_mrad(c['rms_after_p90'])} / {_mrad(c['rms_after_no_ftc_p90'])} / {_mrad(c['rms_after_fault_free_p90'])}"]
         for c in s["table"]]))
    parts.append("<h3>Isolable and non-isolable sensor faults</h3>")
    detection = summary["campaign"]["detection"]
    parts.append(f"<p>Isolable: an invalid reading, or one that fails to explain the torque moving the joint (rigid "
                 f"body plus friction, on the motion the fault produces) by {detection['isolable_torque']:.0%} of "
                 f"tau_max for {detection['visible_time'] * 1e3:g} ms without a break. A reading at rest explains any "
                 f"friction up to the breakaway torque (ftc_core/campaign/metrics.py).</p>")
    parts.append(_table(["class", "joint", "isolable", "of which isolated correctly", "not isolable",
                         "of which reported unisolated", "of which the wrong encoder blamed"],
                        [[c["class"], c["joint"], c["isolable"], c["isolable_correct"], c["not_isolable"],
                          c["not_isolable_unisolated"], c["not_isolable_wrong"]] for c in s["split"]]))
    mine = [r for r in rows if r["config"] == label and not r["fault_free"]]
    sensor = [r for r in mine if r["encoder"] is not None]
    ratio = [(_at(r, "rms_after") or 0) / _at(r, "rms_after_fault_free") for r in mine
             if _at(r, "rms_after_fault_free")]
    parts.append("<h3>Distributions</h3><div class='figs'>")
    parts.append(histogram([_at(r, "detection_delay") for r in sensor], "Detection delay from the onset", 1e3, "ms"))
    parts.append(histogram([_at(r, "detection_after_visible") for r in sensor if _at(r, "visible")],
                           "Detection after the reading crossed 10 mrad", 1e3, "ms"))
    parts.append(histogram([_at(r, "isolation_delay") for r in sensor], "Isolation delay (faulty encoder latched)",
                           1e3, "ms"))
    parts.append(histogram(ratio, "Tracking degradation: post-fault RMS / fault-free twin's", 1.0,
                           "ratio (log scale)", log=True))
    parts.append(roc_curve(s["roc"], "ROC from the logged peaks (threshold swept from 0.1 mrad to 1 rad)"))
    parts.append("</div>")
    return "".join(parts)


def report_html(summary: dict, rows: list[dict]) -> str:
    c = summary["campaign"]
    t = summary.get("timing", {})
    head = (f"<h1>{html.escape(c['title'])}</h1><p>{html.escape(c['file'])}: {summary['runs']} runs of "
            f"{c['duration']:g} s at {1 / c['dt']:g} Hz, seed {summary['seed']}, robot {html.escape(c['robot'])}. "
            f"Model error: mass ±{c['model_error']['mass']:.0%}, inertia ±{c['model_error']['inertia']:.0%}, "
            f"friction ±{c['model_error']['friction']:.0%}.</p>")
    if t:
        head += f"<p>{html.escape(t.get('text', ''))}</p>"
    style = ("body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse;margin:1em 0}"
             "td,th{border:1px solid #bbb;padding:2px 6px;font-size:12px;text-align:right}"
             "th{background:#eee}.figs{display:flex;flex-wrap:wrap;gap:1em}figure{margin:0}"
             "figcaption{font-size:12px;max-width:360px}")
    if len(summary["configs"]) > 1:
        head += "<h2>Configurations compared</h2>" + _markdown_table(comparison(summary))
    body = head + "".join(_config_html(label, s, rows, summary) for label, s in summary["configs"].items())
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(c['title'])}</title>"
            f"<style>{style}</style></head><body>{body}</body></html>\n")
