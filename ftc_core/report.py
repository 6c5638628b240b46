"""Artifacts of a run and the report over every paper scenario.

write_run: one scenario -> DIR/metrics.json, DIR/<plot>.png + DIR/<plot>.csv (and, for
`ftc run`, DIR/traces.csv).  write_report: every built-in scenario into DIR/<name>/, then
DIR/report.html (self-contained: figures inline as base64 PNG), DIR/results.md (the
markdown results table of docs/results.md) and DIR/metrics.json (all scenarios).
"""
from __future__ import annotations

import base64
import html
import json
import re
import time
from pathlib import Path
from typing import Callable

from . import metrics as metrics_mod
from . import plots, scenario as scenario_mod

MM = {"rms_error_before", "max_error_before", "rms_error_after", "max_error_after", "rms_error_settled",
      "recovery_band"}
MS = {"recovery_time", "detection_delay", "isolation_delay", "saturation_time", "suspect_time"}
NM = {"fault_estimate_rms_error", "peak_torque", "rms_torque"}


# Significant digits of the results table: its numbers move from machine to machine and seed
# to seed (quantised encoders turn last-bit differences into other count flips; the measured
# spread is in tests/results_spread.json, written by `make spread`), so it prints two.
TABLE_DIGITS = 2


def _sig(x: float, digits: int) -> str:
    """x to `digits` significant digits, plain decimal (no exponent) where the magnitude allows."""
    if x == 0:
        return "0"
    text = f"{x:.{digits}g}"
    if "e" in text and 1e-4 <= abs(x) < 1e6:
        text = f"{float(text):f}".rstrip("0").rstrip(".")
    return text


def fmt(metric: str, value, ratio: bool = False, digits: int = 3) -> str:
    """A metric value for people: mrad, ms, N m, or a ratio; '—' for null."""
    if value is None:
        return "never" if metric in MS else "—"
    if isinstance(value, bool) or isinstance(value, str):
        return str(value).lower() if isinstance(value, bool) else value
    if ratio:
        return f"{_sig(value, digits)}×"
    if metric in MM:
        return f"{_sig(1e3 * value, digits)} mrad"
    if metric in MS:
        return f"{_sig(1e3 * value, max(digits, 1))} ms"
    if metric in NM:
        return f"{_sig(value, digits)} N m"
    return f"{value:g}"


def write_run(sc, out: Path, progress: Callable[[str], None] | None = None, traces: bool = True) -> dict:
    """Simulate one scenario and write its artifacts into out; returns its metrics."""
    out.mkdir(parents=True, exist_ok=True)
    runs = scenario_mod.run(sc, progress)
    result = metrics_mod.compute(sc, runs)
    start = time.perf_counter()
    result["plots"] = [p.name for p in plots.write_plots(sc, runs, out)]
    if traces:
        plots.write_csv(out / "traces.csv", runs[0].result.t[:-1], plots.trace_columns(sc, runs))
    (out / "metrics.json").write_text(json.dumps(result, indent=2, allow_nan=False) + "\n")
    if progress:
        elapsed = time.perf_counter() - start
        progress(f"[{sc.name}] wrote {out}: metrics.json, {len(result['plots'])} plots ({elapsed:.1f} s)")
    return result


def status(claim: dict) -> str:
    """'holds', 'FAILS', 'known issue' (fails, as its known_issue says) or 'skipped'."""
    if claim["passed"] is None:
        return "skipped"
    if claim["passed"]:
        return "holds"
    return "known issue" if claim.get("known_issue") else "FAILS"


def claim_value(claim: dict, digits: int = 3) -> str:
    """What a claim measured, for people: the value, or why there is none."""
    if claim.get("diverged"):
        return "its variant diverged"
    if claim["passed"] is None:
        return f"not checked: {claim.get('skipped', 'not measured')}"
    return fmt(claim["metric"], claim["value"], "versus" in claim, digits)


def claims_summary(result: dict, baseline: bool = False) -> tuple[int, int, int]:
    """(holding, known issues, checked) claims of one scenario's metrics: its FTC claims, or with
    baseline=True its baselines (claims on the fault injection itself, without FTC)."""
    states = [status(c) for c in result["claims"] if bool(c.get("baseline")) == baseline]
    return states.count("holds"), states.count("known issue"), len(states) - states.count("skipped")


def _claims_cell(result: dict) -> str:
    held, known, total = claims_summary(result)
    base_held, _, base_total = claims_summary(result, baseline=True)
    return (f"{held}/{total}" + (f" ({known} known issue{'s' * (known > 1)})" if known else "")
            + (f" + {base_held}/{base_total} baseline" if base_total else ""))


# --- the results table (results.md, and at the top of report.html) ------------------------------

RESULT_HEADERS = ["Figure", "Joint", "Setting", "Fault",
                  "RMS error after the fault [mrad]: fault-free / FTC / no FTC", "FTC recovery [ms]",
                  "FTC isolation [ms]", "FTC peak τ [N m]", "FTC claims hold (+ baselines)"]
CLAIMS_NOTE = ("The paper publishes no numbers: every bound is this project's own, set from the value "
               "measured over five noise seeds; each claim names the statement of the paper it checks "
               "(report.html, column 'checks'), or none when it is ours alone. Baselines check the "
               "fault injection itself (what happens without FTC) and are counted apart.")
RESULT_NOTE = ("Errors: the true joint angle minus the reference, over the run from the first fault on. "
               "Recovery: back within 2× the pre-fault max error after every switch of the fault "
               "('never': not by the end of the run). Isolation: from the sensor fault to the latch of "
               "the faulty encoder. '—': not applicable. Setting 'firmware tick': `<robot>_ftc_tick`, "
               "two encoders and observer velocity; 'measured velocity': the control law fed the "
               "measured state, no observer (the paper's actuator FTC).")
VARIANT_COLUMNS = [("rms_error_before", "RMS e before"), ("rms_error_after", "RMS e after"),
                   ("max_error_after", "max e after"), ("recovery_time", "recovery"),
                   ("isolation_delay", "isolation"), ("false_alarms", "false alarms"),
                   ("peak_torque", "peak τ"), ("rms_torque", "RMS τ")]
ROLE = re.compile(r"^(fault-free|no ftc|ftc)(?: \((.+)\))?$")


def value(variant: dict, joint: str, metric: str, units: bool = True, digits: int = 3) -> str:
    """One metric of a variant's joint, formatted; '—' where it does not apply (a sensor delay
    on a joint without a sensor fault, a recovery without a fault)."""
    if variant.get("diverged"):
        return f"diverged at {variant['divergence']['time']:g} s"
    m = variant["joints"][joint]
    if metric in ("detection_delay", "isolation_delay") and joint not in variant["fault_joints"]["sensor"]:
        return "—"
    if metric == "recovery_time" and variant["split_time"] is None:
        return "—"
    text = fmt(metric, m[metric], digits=digits)
    return text if units else re.sub(r" (mrad|ms|N m)$", "", text)


def _groups(result: dict) -> list[tuple[str, dict]]:
    """Variants by setting: labels 'ftc', 'no ftc', 'fault-free', optionally with ' (setting)';
    any other label is its own setting, in the role 'ftc'."""
    groups: dict = {}
    for label, v in result["variants"].items():
        match = ROLE.match(label)
        role, key = (match.group(1), match.group(2) or "") if match else ("ftc", label)
        groups.setdefault(key, {})[role] = v
    return [(key or ("firmware tick" if roles.get("ftc", {}).get("loop", "tick") == "tick"
                     else "measured velocity"), roles) for key, roles in groups.items()]


def result_rows(results: list[dict], digits: int = TABLE_DIGITS) -> list[list[str]]:
    """Per figure, focus joint and setting: the post-fault error fault-free / with FTC /
    without, and FTC's recovery, isolation and peak torque (rows of RESULT_HEADERS)."""
    rows = []
    for r in results:
        claims = _claims_cell(r)
        first = True
        for joint in r["focus"]:
            for setting, roles in _groups(r):
                ftc = roles.get("ftc")
                if ftc is None:
                    continue
                faulted = ftc["fault_joints"]["actuator"] + ftc["fault_joints"]["sensor"]
                if faulted and joint not in faulted:        # another joint's fault: not this row
                    continue
                errors = " / ".join(value(roles[role], joint, "rms_error_after", False, digits) if role in roles
                                    else "—" for role in ("fault-free", "ftc", "no ftc"))
                rows.append([r["paper"].get("figure", r["scenario"]) if first else "", joint, setting,
                             "; ".join(ftc["faults"]) or "none", errors]
                            + [value(ftc, joint, k, False, digits) for k in ("recovery_time", "isolation_delay",
                                                                              "peak_torque")]
                            + [claims if first else ""])
                first = False
    return rows


def row_keys(rows: list[list[str]]) -> list[str]:
    """A stable name per results-table row: its figure (carried down from the row that shows
    it), joint, setting and fault; tests/results_spread.json keys its tolerances by these."""
    keys, figure = [], ""
    for row in rows:
        figure = row[0] or figure
        keys.append(" | ".join([figure] + list(row[1:4])))
    return keys


def results_markdown(results: list[dict]) -> str:
    """results.md for docs/results.md: the results table, then where we differ from the paper and
    why, then the claims that fail today.  Generated from the metrics, never typed."""
    lines = ["| " + " | ".join(RESULT_HEADERS) + " |", "|---|---|---|---|---:|---:|---:|---:|:---:|"]
    lines += ["| " + " | ".join(row) + " |" for row in result_rows(results)]
    lines += ["", f"Generated by `ftc report` (every variant, claim and plot: `report.html`). {RESULT_NOTE} "
                  f"{CLAIMS_NOTE}"]
    diffs = [(r["paper"].get("figure", r["scenario"]), r["paper"]["differences"]) for r in results
             if r["paper"].get("differences")]
    if diffs:
        lines += ["", "Where we differ from the paper, and why:", ""]
        lines += [f"- **{fig}.** {' '.join(text.split())}" for fig, text in diffs]
    issues = [(r["paper"].get("figure", r["scenario"]), c) for r in results for c in r["claims"]
              if status(c) == "known issue"]
    if issues:
        lines += ["", "Claims that fail today (known issues):", ""]
        lines += [f"- **{fig}:** {c['text']} — measured {claim_value(c, TABLE_DIGITS)}. "
                  f"{c['known_issue'][0].upper() + c['known_issue'][1:]}." for fig, c in issues]
    return "\n".join(lines) + "\n"


# --- report.html -------------------------------------------------------------------------------

CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.6em 0;font-size:.85em}td,th{border:1px solid #ccc;padding:.25em .5em}
th{background:#f3f3f3}td.num{text-align:right;white-space:nowrap}.pass{color:#070}.fail{color:#b00;font-weight:bold}
img{max-width:100%;border:1px solid #ddd;margin:.4em 0}h2{border-bottom:2px solid #ddd;margin-top:2em}
.note{background:#f8f8f0;padding:.5em .8em;border-left:3px solid #cc9}figure{margin:1em 0}
figcaption{font-size:.8em;color:#555}.diverged{color:#b00;font-weight:bold}
footer,.stamp{font-size:.8em;color:#555}"""


def _table(headers, rows, numeric_from=1) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in headers)
    body = "".join("<tr>" + "".join(f"<td{' class=num' if k >= numeric_from else ''}>{c}</td>"
                                    for k, c in enumerate(row)) + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _png(path: Path) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(path.stem)}" src="data:image/png;base64,{data}">'


def _claims_html(result) -> str:
    rows = []
    for c in result["claims"]:
        state = status(c)
        cls = {"holds": "pass", "FAILS": "fail", "known issue": "fail"}.get(state, "")
        text = html.escape(c["text"]) + (f"<br><i>known issue: {html.escape(c['known_issue'])}</i>"
                                         if state == "known issue" else "")
        checks = "baseline: the fault injection" if c.get("baseline") else c.get("checks", "ours")
        rows.append([f'<span class="{cls}">{state}</span>', text, html.escape(checks),
                     html.escape(claim_value(c))])
    return _table(["", "claim", "checks", "measured"], rows, numeric_from=3)


def _measured_html(result) -> str:
    headers = ["variant", "joint"] + [h for _, h in VARIANT_COLUMNS] + ["faults"]
    rows = [[html.escape(label), joint] + [html.escape(value(v, joint, k)) for k, _ in VARIANT_COLUMNS]
            + [html.escape("; ".join(v["faults"]) or "none")]
            for label, v in result["variants"].items() for joint in result["focus"]]
    return _table(headers, rows, numeric_from=2)


def _inline(text: str) -> str:
    """Plain text with `code` spans, as HTML."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", html.escape(text))


def stamp() -> str:
    """What produced the page, and when: the version, the commit (in a checkout), the date."""
    from datetime import datetime, timezone

    from .version import describe

    return f"ftc {describe()}; {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}"


def summary_text(results) -> str:
    held, known, total = (sum(claims_summary(r)[k] for r in results) for k in range(3))
    base_held, _, base_total = (sum(claims_summary(r, baseline=True)[k] for r in results) for k in range(3))
    return (f"FTC claims hold: {held} / {total}" + (f" ({known} known issues)" if known else "")
            + f"; baselines hold: {base_held} / {base_total}")


def report_html(results: list[dict], out: Path, wall: float) -> str:
    """One self-contained page: the results table, then per figure what the paper shows, what
    we measured, the claims, where we differ, and the plots inline."""
    summary = [[html.escape(r["paper"].get("figure", "")), f"<a href='#{r['scenario']}'>{r['scenario']}</a>",
                html.escape(r["title"]), str(len(r["variants"])), _claims_cell(r)] for r in results]
    parts = [f"<!doctype html><html><head><meta charset='utf-8'><title>FTC results</title>"
             f"<style>{CSS}</style></head><body>",
             "<h1>Fault-tolerant control of the ED-7220C: the paper's results, re-run</h1>",
             f"<p class='stamp'>{html.escape(stamp())}</p>",
             "<p>Ali, Mehmood &amp; Iqbal, <i>Fault-tolerant scheme for robotic manipulator</i>, PLoS ONE "
             "2021, section 4 (Figs 10–18). Every number comes from the generated C: the firmware tick "
             "(<code>&lt;robot&gt;_ftc_tick</code>: two encoders per joint, observer velocity) or, in "
             "variants marked <i>measured velocity</i>, the control law fed the measured state "
             "(<code>&lt;robot&gt;_closed_loop</code>, no observer: the paper's actuator FTC, its Fig 7). "
             f"Produced by <code>ftc report</code> in {wall:.1f} s; {summary_text(results)}.</p>",
             _table(["figure", "scenario", "title", "variants", "claims hold"], summary, numeric_from=3),
             "<h2>Results</h2>",
             _table(RESULT_HEADERS, [[html.escape(c) for c in row] for row in result_rows(results)],
                    numeric_from=4),
             f"<p>{_inline(RESULT_NOTE)} {_inline(CLAIMS_NOTE)}</p>"]
    for r in results:
        fig = r["paper"].get("figure", r["scenario"])
        parts.append(f"<h2 id='{r['scenario']}'>{html.escape(fig)}: {html.escape(r['title'])}</h2>")
        parts.append(f"<p><b>What the paper shows.</b> {html.escape(r['paper'].get('shows', '—'))}</p>")
        for label, v in r["variants"].items():
            if v.get("diverged"):
                d = v["divergence"]
                parts.append(f"<p class='diverged'>Variant {html.escape(label)} DIVERGED at t = {d['time']:g} s "
                             f"({html.escape(d['joint'])}: {html.escape(d['reason'])}); its metrics are not "
                             "computed.</p>")
        parts.append("<p><b>What we measured</b> (focus joints, every variant):</p>" + _measured_html(r))
        parts.append("<p><b>Claims</b> (checked from metrics.json):</p>" + _claims_html(r))
        if r["paper"].get("differences"):
            text = _inline(r["paper"]["differences"])
            parts.append(f"<p class='note'><b>Where we differ.</b> {text}</p>")
        for name in r["plots"]:
            caption = html.escape(f"{plots.PLOT_DOC[Path(name).stem]}; data: {r['scenario']}/"
                                  f"{Path(name).stem}.csv")
            image = _png(out / r["scenario"] / name)
            parts.append(f"<figure>{image}<figcaption>{caption}</figcaption></figure>")
    parts.append(f"<footer>{html.escape(stamp())}</footer></body></html>")
    return "\n".join(parts)


README_BEGIN = "<!-- results: generated by `make results` (ftc report --readme docs/results.md); do not edit by hand -->"
README_END = "<!-- end of results -->"


def check_readme(readme: Path, markers: tuple[str, str] = (README_BEGIN, README_END), what: str = "results") -> str:
    """The README's text, if it can take a generated block between `markers` (else an --readme error)."""
    from ftc_input import InputError

    try:
        text = readme.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"--readme {readme}", None, f"cannot read: {getattr(exc, 'strerror', None) or exc}") from None
    if markers[0] not in text or markers[1] not in text:
        raise InputError(f"--readme {readme}", None, f"no {what} markers ({markers[0]!r} ... {markers[1]!r})")
    return text


def readme_block(text: str, markers: tuple[str, str] = (README_BEGIN, README_END)) -> str:
    """What a README's text holds between `markers`, stripped."""
    return text.split(markers[0], 1)[1].split(markers[1], 1)[0].strip()


def splice_readme(readme: Path, block: str, markers: tuple[str, str] = (README_BEGIN, README_END),
                  what: str = "results") -> None:
    """Put `block` between the README's markers (so the README's table is the command's): by
    default results.md between the results markers; the campaign passes its own."""
    text = check_readme(readme, markers, what)
    head, rest = text.split(markers[0], 1)
    _, tail = rest.split(markers[1], 1)
    readme.write_text(f"{head}{markers[0]}\n{block.rstrip()}\n{markers[1]}{tail}", encoding="utf-8")


def write_report(out: Path, names=None, progress: Callable[[str], None] | None = None,
                 generated=()) -> list[dict]:
    """Run every built-in scenario (or `names`) into out/<name>/ and write the report files."""
    start = time.perf_counter()
    names = names or scenario_mod.builtin_names()
    scenarios = [scenario_mod.load(n, generated=generated) for n in names]    # validate all before running any
    results = []
    for k, sc in enumerate(scenarios, 1):
        if progress:
            progress(f"[{k}/{len(scenarios)}] {sc.name}: {sc.title}")
        results.append(write_run(sc, out / sc.name, progress, traces=False))
    wall = time.perf_counter() - start
    (out / "results.md").write_text(results_markdown(results))
    (out / "metrics.json").write_text(json.dumps({r["scenario"]: r for r in results}, indent=2,
                                                 allow_nan=False) + "\n")
    (out / "report.html").write_text(report_html(results, out, wall))
    if progress:
        progress(f"wrote {out / 'report.html'}, results.md and metrics.json in {wall:.1f} s")
    return results

