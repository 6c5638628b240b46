"""The `ftc` command: list, run (plots with the CSV behind each), --compare, --fault, report,
and one-line errors with exit code 2."""
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ftc_core import plots
from ftc_core import report as report_mod
from ftc_core.cli import main
from ftc_core.design import residual_threshold
from ftc_core.scenario import builtin_names, load

ROOT = Path(__file__).resolve().parents[1]
PAPER = [f"fig{k}" for k in range(10, 19)]
SMALL = """title = "small"
robot = "ed7220c"
duration = 4.0
dt = 0.001
focus = ["waist"]
[reference]
waist = { type = "sinusoid", offset = 0.0, amplitude = 0.2, frequency = 0.3, ramp = 1.0 }
shoulder = { type = "hold", value = -0.5 }
elbow = { type = "hold", value = 0.8 }
"""


def _png_ok(path: Path):
    """A real, non-blank picture."""
    import matplotlib.image

    img = matplotlib.image.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 400, path
    grey = img[..., :3].mean(axis=2)
    assert grey.std() > 0.05 and (grey < 0.5).mean() > 0.005, f"{path} looks blank"


@pytest.fixture(scope="module")
def fig10(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig10")
    assert main(["run", "fig10", "--out", str(out), "--quiet"]) == 0
    return out, json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def sensor_run(tmp_path_factory):
    """A small scenario with a sensor fault injected from the command line, FTC on and off."""
    folder = tmp_path_factory.mktemp("sensor")
    (folder / "small.toml").write_text(SMALL)
    out = folder / "out"
    code = main(["run", str(folder / "small.toml"), "--out", str(out), "--quiet", "--compare", "ftc=on,off",
                 "--fault", "sensor:waist:primary:offset:t=2:mag=0.3"])
    assert code == 0
    return out, json.loads((out / "metrics.json").read_text())


def test_list_names_every_paper_scenario(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    for name in PAPER:
        line = next(l for l in lines if l.startswith(name + " "))
        assert f"Fig {name[3:]}" in line and load(name).title in line


def test_run_writes_metrics_traces_and_the_right_plots(fig10):
    out, data = fig10
    assert data["scenario"] == "fig10" and len(data["variants"]) == 6
    assert data["plots"] == ["position.png", "torque.png", "fault_estimate.png"]
    assert sorted(p.name for p in out.glob("*.png")) == sorted(data["plots"])
    for png in data["plots"]:
        _png_ok(out / png)
        assert (out / png).with_suffix(".csv").is_file()
    traces = plots.read_csv(out / "traces.csv")
    assert traces["t"].size == 12000 and "q:elbow:ftc" in traces and "R_primary:elbow:ftc" in traces
    assert all(c["passed"] for c in data["claims"])


def test_position_csv_is_what_the_metrics_measure(fig10):
    out, data = fig10
    csv = plots.read_csv(out / "position.csv")
    assert csv["t"][0] == 0 and np.diff(csv["t"]).max() == pytest.approx(1e-3)
    after = csv["t"] >= 8.0
    for label, v in data["variants"].items():
        q, err = csv[f"q:elbow:{label}"], csv[f"error_mrad:elbow:{label}"]
        np.testing.assert_allclose(err, 1e3 * (q - csv["q_d:elbow"]), atol=2e-3)   # mrad; CSV 7 digits
        assert np.abs(err[after]).max() == pytest.approx(1e3 * v["joints"]["elbow"]["max_error_after"], rel=1e-5)
    assert np.ptp(csv["q_d:elbow"]) == pytest.approx(0.4, abs=1e-6)


def test_torque_and_fault_estimate_csvs(fig10):
    out, data = fig10
    tau = plots.read_csv(out / "torque.csv")
    assert np.all(tau["tau_max:elbow"] == 20.0) and np.all(tau["-tau_max:elbow"] == -20.0)
    for label, v in data["variants"].items():
        assert np.abs(tau[f"tau:elbow:{label}"]).max() == pytest.approx(v["joints"]["elbow"]["peak_torque"], rel=1e-6)
    est = plots.read_csv(out / "fault_estimate.csv")
    t = est["t"]
    assert np.all(est["fault:elbow"][t < 8.0] == 0) and np.all(est["fault:elbow"][t >= 8.0] == 6.0)
    assert "f_hat:elbow:no ftc" not in est                        # no adaptation, no estimate drawn
    late = t >= 11.0
    assert abs(est["f_hat:elbow:ftc (measured velocity)"][late].mean() - 6.0) < 0.3


def test_compare_and_fault_from_the_command_line(sensor_run):
    out, data = sensor_run
    assert list(data["variants"]) == ["ftc=on", "ftc=off"]
    on, off = data["variants"]["ftc=on"], data["variants"]["ftc=off"]
    assert on["faults"] == off["faults"] == ["sensor waist primary offset 0.3 rad at 2 s"]
    assert (on["sensor_ftc"], on["adapt_f"], off["sensor_ftc"], off["adapt_f"]) == (True, True, False, False)
    assert on["joints"]["waist"]["isolation_delay"] <= 0.005 and off["joints"]["waist"]["isolation_delay"] is None
    assert data["plots"] == ["position.png", "torque.png", "residuals.png", "isolation.png", "active_sensor.png"]
    for png in data["plots"]:
        _png_ok(out / png)


def test_residual_and_active_sensor_csvs(sensor_run):
    out, data = sensor_run
    res = plots.read_csv(out / "residuals.csv")
    t = res["t"]
    # the shipped default: the residual threshold derived from 48 counts/degree and 0.1 mrad noise
    thr = residual_threshold(np.radians(1 / 48), 1e-4)
    assert np.allclose(res["threshold:waist"], thr, rtol=1e-9) and np.allclose(res["-threshold:waist"], -thr, rtol=1e-9)
    for label in data["variants"]:
        rp = res[f"R_primary:waist:{label}"]
        assert np.abs(rp[t < 2.0]).max() < thr                  # no fault: within the thresholds
        assert np.abs(rp[(t >= 2.0) & (t < 2.01)]).max() > 0.22  # the 0.3 rad offset crosses them
        assert np.abs(res[f"R_backup:waist:{label}"]).max() < thr
    active = plots.read_csv(out / "active_sensor.csv")
    on, off = active["active:waist:ftc=on"], active["active:waist:ftc=off"]
    switch = t[np.argmax(on > 0.5)]
    assert 2.0 <= switch <= 2.02 and np.all(on[t >= switch] == 1) and np.all(on[t < switch] == 0)
    assert np.all(off == 0)


def test_actuator_fault_from_the_command_line(tmp_path):
    (tmp_path / "small.toml").write_text(SMALL)
    out = tmp_path / "out"
    assert main(["run", str(tmp_path / "small.toml"), "--out", str(out), "--quiet",
                 "--fault", "actuator:waist:abrupt:t=2:mag=4"]) == 0
    data = json.loads((out / "metrics.json").read_text())
    assert data["variants"]["base"]["faults"] == ["actuator waist abrupt 4 N m at 2 s"]
    est = plots.read_csv(out / "fault_estimate.csv")
    assert np.all(est["fault:waist"][est["t"] >= 2.0] == 4.0)


def test_compare_skips_the_files_claims(tmp_path):
    out = tmp_path / "fig14"
    assert main(["run", "fig14", "--out", str(out), "--quiet", "--compare", "ftc=on,off", "--check"]) == 0
    data = json.loads((out / "metrics.json").read_text())
    assert list(data["variants"]) == ["ftc=on", "ftc=off"]
    assert data["claims"] and all(c["passed"] is None for c in data["claims"])


@pytest.mark.parametrize("args, expected", [
    (["run", "{bad}"], "bad.toml: faults[0]: field 'joint': unknown joint 'elbw' (joints: waist, shoulder, "),
    (["run", "fig99"], "unknown scenario 'fig99' (built-in: fig10, "),
    (["run", "fig10", "--fault", "actuator:elbow:abrupt:t=20:mag=5"], "field 't0': 20 s is not before the end"),
    (["run", "fig10", "--compare", "ftc=sometimes"], "--compare 'ftc=sometimes': field 'ftc': values must be on or off"),
    (["run", "{tmp}"], "{tmp}: is a directory, not a scenario file"),
    (["run", "fig10", "--out", ""], "--out: must name a folder, got ''"),
    (["run", "fig10", "--generated", "{tmp}/nowhere"], "--generated {tmp}/nowhere: no such folder"),
    (["run", "fig10", "--generated", "{bad}"], "--generated {bad}: not a folder"),
    (["report", "--generated", "{tmp}/nowhere"], "--generated {tmp}/nowhere: no such folder"),
    (["report", "--only", ""], "--only: must name a scenario (see `ftc list`), got ''"),
])
def test_errors_are_one_line_with_exit_code_2(tmp_path, args, expected):
    bad = tmp_path / "bad.toml"
    bad.write_text(SMALL + '[[faults]]\ntype = "actuator"\njoint = "elbw"\nkind = "abrupt"\nt0 = 1.0\nmagnitude = 1.0\n')
    argv = [a.replace("{bad}", str(bad)).replace("{tmp}", str(tmp_path)) for a in args]
    out = [] if "--out" in argv else ["--out", str(tmp_path / "o")]
    proc = subprocess.run([sys.executable, "-m", "ftc_core.cli", *argv, *out],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert expected.replace("{bad}", str(bad)).replace("{tmp}", str(tmp_path)) in proc.stderr, proc.stderr
    assert not (tmp_path / "o").exists() and not (ROOT / ".ftc-write-test").exists()


def test_a_missing_ftc_generated_entry_is_one_line_naming_it(tmp_path):
    """$FTC_GENERATED, like --generated, lists folders that must exist (empty entries are skipped)."""
    env = {**os.environ, "FTC_GENERATED": f"{tmp_path}::{tmp_path / 'nowhere'}"}
    proc = subprocess.run([sys.executable, "-m", "ftc_core.cli", "list"], capture_output=True, text=True,
                          cwd=ROOT, timeout=120, env=env)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == f"$FTC_GENERATED: entry '{tmp_path / 'nowhere'}': no such folder (folders separated by ':')\n"
    env["FTC_GENERATED"] = f"{tmp_path}:"
    assert subprocess.run([sys.executable, "-m", "ftc_core.cli", "list"], capture_output=True, cwd=ROOT,
                          timeout=120, env=env).returncode == 0


def test_a_reader_that_leaves_early_gets_no_error():
    """`ftc list | head -1`: the pipe closes under ftc; it ends as a SIGPIPE would, saying nothing.
    The read end is closed before ftc writes, so every write fails with EPIPE."""
    proc = subprocess.Popen([sys.executable, "-m", "ftc_core.cli", "list"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=ROOT)
    proc.stdout.close()
    assert proc.wait(timeout=120) == 141 and proc.stderr.read() == ""


@pytest.mark.parametrize("command, absent, expected", [
    ("ftc_core.cli campaign ed7220c --runs 1", "pyarrow",
     "ftc campaign: needs the campaign extra (missing: pyarrow): pip install 'ftc-toolchain[campaign]'"),
    ("ftc_core.cli campaign ed7220c --runs 1 --scheduler tcp://127.0.0.1:1", "distributed",
     "ftc campaign: needs the campaign extra (missing: distributed)"),
    ("ftc_core.cli panel", "dash", "ftc panel: needs the panel extra (missing: dash): pip install 'ftc-toolchain[panel]'"),
    ("codegen", "casadi", "python -m codegen: needs the codegen extra (missing: casadi)"),
])
def test_a_missing_extra_is_one_line_naming_it(tmp_path, command, absent, expected):
    """A plain `pip install .` has none of the extras; the commands that need one say which, exit 2
    (the module is hidden the way a missing one fails: import raises ImportError)."""
    module, *argv = command.split()
    code = (f"import runpy, sys; sys.modules[{absent!r}] = None; sys.argv = ['x', *{argv!r}]; "
            f"runpy.run_module({module!r}, run_name='__main__')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert expected in proc.stderr, proc.stderr


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["report", "--out", str(out), "--quiet", "--check"]) == 0
    return out


def test_report_is_one_self_contained_html_with_every_figure(report):
    text = (report / "report.html").read_text()
    all_metrics = json.loads((report / "metrics.json").read_text())
    assert list(all_metrics) == builtin_names() and set(PAPER) <= set(all_metrics)
    images = re.findall(r"<img [^>]*src=\"([^\"]+)\"", text)
    assert len(images) == sum(len(m["plots"]) for m in all_metrics.values())
    assert all(src.startswith("data:image/png;base64,") for src in images)
    assert not re.search(r"(src|href)=[\"'](?!data:|#)", text)      # nothing outside the file
    for name, m in all_metrics.items():
        fig = m["paper"].get("figure", name)
        assert f"<h2 id='{name}'>{fig}:" in text and m["paper"]["shows"][:40] in text
        for png in m["plots"]:
            _png_ok(report / name / png)


def test_results_md_is_generated_from_the_metrics(report):
    md = (report / "results.md").read_text()
    all_metrics = json.loads((report / "metrics.json").read_text())
    rows = [l for l in md.splitlines() if l.startswith("| ")]
    assert rows[0].startswith("| Figure | Joint | Setting |")
    for name, m in all_metrics.items():
        assert any(r.startswith(f"| {m['paper'].get('figure', name)} |") for r in rows)
    fig10 = next(r for r in rows if r.startswith("| Fig 10 |")).split(" | ")
    v = all_metrics["fig10"]["variants"]
    errors = [report_mod.value(v[k], "elbow", "rms_error_after", False, report_mod.TABLE_DIGITS)
              for k in ("fault-free", "ftc", "no ftc")]
    assert fig10[4] == " / ".join(errors)
    assert "Where we differ from the paper" in md


NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e-?\d+)?")


def _table(md: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip("|").split("|")] for line in md.splitlines()
            if line.startswith("| ") and not line.startswith("| Figure")]


def test_readme_results_are_the_reports(report):
    """The results block of docs/results.md is what `ftc report` writes on this machine (`make results`
    splices it), to the spread measured over noise seeds and libm code paths: the same rows,
    faults and claims, every text equal, each number within the column's tolerance from
    tests/results_spread.json (`make spread`), plus one unit of its last printed significant
    digit: both sides are rounded to report.TABLE_DIGITS, so values within the tolerance that
    straddle a rounding boundary print one unit apart (134.9 and 135.1 ms as 130 and 140)."""
    from ftc_core.report import README_BEGIN, README_END

    readme = (ROOT / "docs" / "results.md").read_text()
    block = readme.split(README_BEGIN, 1)[1].split(README_END, 1)[0].strip()
    ours = (report / "results.md").read_text().strip()
    ours_rows, theirs_rows = _table(ours), _table(block)
    assert len(ours_rows) == len(theirs_rows)
    notes = [NUMBER.sub("#", text.split("\n\n", 1)[1]) for text in (block, ours)]
    assert notes[0] == notes[1]                     # the notes, the differences and the known issues
    tolerance = json.loads((ROOT / "tests" / "results_spread.json").read_text())["tolerance"]
    columns = {4: "rms_error_after [mrad]", 5: "recovery [ms]", 6: "isolation [ms]", 7: "peak torque [N m]"}
    for key, mine, readme_row in zip(report_mod.row_keys(ours_rows), ours_rows, theirs_rows):
        assert mine[:4] == readme_row[:4] and mine[8] == readme_row[8], (mine, readme_row)
        for k, column in columns.items():
            a, b = NUMBER.findall(mine[k]), NUMBER.findall(readme_row[k])
            assert NUMBER.sub("#", mine[k]) == NUMBER.sub("#", readme_row[k]) and len(a) == len(b), (mine, k)
            for x, y in zip(a, b):
                size = max(abs(float(x)), abs(float(y)))
                unit = 10.0 ** (math.floor(math.log10(size)) - (report_mod.TABLE_DIGITS - 1)) if size else 0.0
                allowed = tolerance[f"{key} :: {column}"] * size + unit
                assert abs(float(x) - float(y)) <= allowed, (mine[:4], column, x, y, allowed)
