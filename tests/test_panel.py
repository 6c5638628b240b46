"""The front panel without a browser: fields <-> scenario tables, the loader's messages, the
figures' reduction of 12 000 ticks, and a run equal to `ftc run` on the saved file."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ftc_core import scenario
from ftc_core.panel import app, figures, form, runner
from ftc_core.panel.figures import BINS, band, envelope

ROOT = Path(__file__).resolve().parent.parent


def fields_of(name: str) -> dict:
    """The page's fields after loading a shipped scenario."""
    table = runner.read_file(scenario.resolve(name).read_text(), name)
    values = app._fill(table, name)
    return dict(zip(app.layout.FORM, values))


def summary(sc) -> dict:
    """What a run depends on, comparable across two loads."""
    return {"title": sc.title, "robot": sc.robot, "duration": sc.duration, "dt": sc.dt, "focus": sc.focus,
            "references": repr(sc.references), "bandwidth": sc.bandwidth.tolist(),
            "threshold": None if sc.threshold is None else sc.threshold.tolist(), "gamma_rho": sc.gamma_rho, "sensing": sc.sensing,
            "faults": [(f.id, f.model) for f in sc.faults], "claims": sc.claims, "paper": sc.paper,
            "variants": [(v.label, v.loop, v.friction, v.flags, [f.id for f in v.faults]) for v in sc.variants]}


@pytest.mark.parametrize("name", scenario.builtin_names())
def test_a_loaded_scenario_through_the_fields_is_the_same_scenario(name):
    sc, text = runner.validate(form.scenario_table(fields_of(name)), name)
    assert summary(sc) == summary(scenario.load(name))
    assert tomllib.loads(text) == form.scenario_table(fields_of(name))


def test_toml_text_round_trips_every_shipped_file():
    for name in scenario.builtin_names():
        table = tomllib.loads(scenario.resolve(name).read_text())
        assert tomllib.loads(form.toml_text(table)) == table, name


@pytest.mark.parametrize("text, value", [("0.3", 0.3), ("12", 12), ("[1, 4.5]", [1, 4.5]), ("true", True),
                                         ("abc", "abc"), ("  ", None), ("", None), (None, None),
                                         ("[[1, 2], [3, 4]]", [[1, 2], [3, 4]]), ("1e-4", 1e-4)])
def test_a_cell_is_read_as_a_toml_value_or_kept_as_typed(text, value):
    assert form.cell_value(text) == value
    if value is not None and not isinstance(value, str):
        assert form.cell_value(form.cell_text(value)) == value


# the start of each message: the file and the field (the loader words the rest)
@pytest.mark.parametrize("edit, start", [
    (lambda f: f.update(duration="abc"), "fig16.toml: field 'duration': "),
    (lambda f: f["faults"][0].update(joint="elbw"), "fig16.toml: faults[0]: field 'joint': "),
    (lambda f: f["faults"][0].update(kind="bent"), "fig16.toml: faults[0]: field 'kind': "),
    (lambda f: f.update(bandwidth="[60, 60]"), "fig16.toml: controller: field 'bandwidth': "),
    (lambda f: f["reference"][0].update(times="[1.0, 4.0, 7.0]"), "fig16.toml: reference.waist: "),
])
def test_a_bad_field_gets_the_loaders_message_for_the_same_file(edit, start, tmp_path):
    fields = fields_of("fig16")
    edit(fields)
    table = form.scenario_table(fields)
    bad = tmp_path / "fig16.toml"
    bad.write_text(form.toml_text(table))
    with pytest.raises(scenario.ScenarioError) as loader:
        scenario.load(bad)
    with pytest.raises(runner.SetupError) as panel:
        runner.validate(table, "fig16")
    assert str(panel.value) == str(loader.value).replace(str(bad), "fig16.toml")
    assert str(panel.value).startswith(start) and len(str(panel.value)) > len(start) + 5
    assert "\n" not in str(panel.value)


def test_claims_are_kept_while_their_variants_are_in_the_set_up():
    fields = fields_of("fig16")
    fields["variants"] = [dict(v) for v in app.PRESET_VARIANTS]
    kept = form.scenario_table(fields)["claims"]
    assert len(kept) == 5 and len(fields["extras"]["claims"]) == 9    # fig16 has 9 claims, 5 on these variants
    assert all({c["variant"], c.get("versus", "ftc")} <= {"ftc", "no ftc", "fault-free"} for c in kept)


def test_the_envelope_keeps_every_spike_and_the_band_keeps_the_mean():
    t = np.arange(12000) * 1e-3
    chatter = 0.5 * (-1.0) ** np.arange(t.size)                     # tick-to-tick, as a sliding mode
    y = np.sin(t) + 0.02 * chatter
    y[5003], y[9000] = 2.0, -3.0
    y[7000:7010] = np.nan
    ts, ys = envelope(t, y)
    assert len(ys) <= 2 * BINS + 2 and np.all(np.diff(ts) >= 0)     # + a gap in the one or two NaN bins
    assert np.nanmax(ys) == 2.0 and np.nanmin(ys) == -3.0 and np.isnan(ys).any()
    clean = np.sin(t)
    mid, lo, hi, mean = band(t, clean + chatter)
    assert np.all(lo <= mean) and np.all(mean <= hi) and np.all(hi - lo > 0.99)   # the chatter: the band
    assert np.max(np.abs(mean - np.interp(mid, t, clean))) < 2e-3       # its mean: the wave


@pytest.fixture(scope="module")
def fig16_three():
    fields = fields_of("fig16")
    fields["variants"] = [dict(v) for v in app.PRESET_VARIANTS]
    return runner.evaluate(form.scenario_table(fields), "fig16")


def test_the_saved_file_gives_the_same_metrics_with_ftc_run(fig16_three, tmp_path):
    saved = tmp_path / "fig16.toml"
    saved.write_text(fig16_three.toml)
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "ftc_core.cli", "run", str(saved), "--out", str(out), "--quiet"],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    by_cli = json.loads((out / "metrics.json").read_text())
    mine = fig16_three.metrics
    assert by_cli["variants"].keys() == mine["variants"].keys() == {"ftc", "no ftc", "fault-free"}
    for label, v in mine["variants"].items():
        for joint, values in v["joints"].items():
            for key, value in values.items():
                other = by_cli["variants"][label]["joints"][joint][key]
                number = isinstance(value, float)
                assert other == (pytest.approx(value, rel=1e-9, abs=1e-12) if number else value), (label, joint, key)
    assert [c["passed"] for c in by_cli["claims"]] == [c["passed"] for c in mine["claims"]] == [True] * 5


def test_the_page_measures_the_joints_it_shows_as_ftc_run_does(fig16_three):
    fields = fields_of("fig16")
    fields["variants"] = [dict(v) for v in app.PRESET_VARIANTS]
    shown = runner.evaluate(form.scenario_table(fields), "fig16", every_joint=False)
    joints = {shown.scenario.joints[j] for j in runner.shown_joints(shown.scenario)}
    assert joints == {"waist"}                     # fig16's focus, and its claims' joint
    for label, v in shown.metrics["variants"].items():
        assert v["joints"] == {j: fig16_three.metrics["variants"][label]["joints"][j] for j in joints}
    assert shown.metrics["claims"] == fig16_three.metrics["claims"]


def test_the_variants_run_on_two_threads_as_one_after_the_other():
    fields = fields_of("fig16")
    fields["variants"] = [dict(v) for v in app.PRESET_VARIANTS]
    sc, _ = runner.validate(form.scenario_table(fields), "fig16")
    assert runner.WORKERS == min(2, os.cpu_count())
    one_by_one, (shared, cpu) = scenario.run(sc), runner.run_variants(sc)
    assert cpu > 0
    assert [r.variant.label for r in shared] == ["ftc", "no ftc", "fault-free"]
    for a, b in zip(one_by_one, shared):
        for name in ("t", "x", "xc", "s", "tau", "diag"):
            assert np.array_equal(getattr(a.result, name), getattr(b.result, name), equal_nan=True), (a.variant.label, name)
    assert len({id(r) for r in runner._robots[sc.model]}) == runner.WORKERS     # a robot (C buffers) per thread


def test_the_figures_show_every_variant_and_mark_the_fault_and_the_isolation(fig16_three):
    figs = figures.all_figures(fig16_three, "tok")
    assert list(figs) == list(figures.FIGURES)
    legend = {t["name"] for t in figs["position"]["data"] if t["showlegend"]}
    assert {"ftc", "no ftc", "fault-free", "reference q_d"} <= legend
    shapes = figs["sensors"]["layout"]["shapes"]
    edges = [s["x0"] for s in shapes if s["line"]["color"] == "black"]
    isolated = [s["x0"] for s in shapes if s["line"]["dash"] == "dash"]
    assert edges == [5.0]
    # the ftc variant latches the primary within the claim's 20 ms; without sensor FTC nothing
    ftc = fig16_three.metrics["variants"]["ftc"]["joints"]["waist"]
    assert isolated == [pytest.approx(5.0 + ftc["isolation_delay"], abs=1e-9)]
    assert all(f["layout"]["meta"] == "tok" for f in figs.values())
    json.dumps(figs)                               # plain JSON: base64 typed arrays, no numpy


def test_the_server_binds_this_machine_only_by_default():
    from ftc_core.cli import _parser

    args = _parser().parse_args(["panel"])
    assert (args.host, args.port, args.robot) == ("127.0.0.1", 8050, None)


def test_an_unknown_robot_is_one_line_and_exit_2():
    done = subprocess.run([sys.executable, "-m", "ftc_core.cli", "panel", "--robot", "nope"],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2
    assert done.stderr.strip().startswith("--robot: unknown robot 'nope' (robots: ")
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_file_with_an_unknown_robot_is_refused_in_the_loaders_words(tmp_path):
    table = tomllib.loads(scenario.resolve("fig10").read_text())
    table["robot"] = "nope"
    bad = tmp_path / "mine.toml"
    bad.write_text(form.toml_text(table))
    with pytest.raises(scenario.ScenarioError) as loader:
        scenario.load(bad)
    with pytest.raises(runner.SetupError) as panel:
        app._fill(table, "mine")
    assert str(panel.value) == str(loader.value).replace(str(bad), "mine.toml")


@pytest.mark.parametrize("port", ["-1", "0", "70000", "abc"])
def test_the_port_is_checked_when_the_options_are_read(port, capsys):
    """1 to 65535 only: 0 would be any free port, not the one printed."""
    from ftc_core.cli import _parser

    with pytest.raises(SystemExit) as info:
        _parser().parse_args(["panel", "--port", port])
    assert info.value.code == 2
    assert "argument --port: must be an integer from 1 to 65535, got " in capsys.readouterr().err


@pytest.mark.parametrize("argv, start", [
    (["--host", "999.1.1.1"], "--host 999.1.1.1: cannot resolve it: "),
    (["--host", "192.0.2.1"], "--host 192.0.2.1: cannot listen on 192.0.2.1:"),     # not this machine's
    (["--scenario", "{bad}"], "{bad}: field 'duration': must be > 0, got -3.0"),
])
def test_a_bad_host_or_scenario_is_one_line_and_exit_2_before_serving(tmp_path, argv, start):
    bad = tmp_path / "bad.toml"
    bad.write_text(scenario.resolve("fig16").read_text().replace("duration = 12.0", "duration = -3.0"))
    argv = [a.replace("{bad}", str(bad)) for a in argv]
    done = subprocess.run([sys.executable, "-m", "ftc_core.cli", "panel", "--port", "18059", *argv],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith(start.replace("{bad}", str(bad))) and done.stderr.count("\n") == 1, done.stderr


def test_a_port_in_use_is_refused_naming_it():
    import socket

    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(runner.SetupError, match=rf"^--port {port}: cannot listen on 127.0.0.1:{port}: "):
            app.check_address("127.0.0.1", port)
    app.check_address("127.0.0.1", port)          # free again
