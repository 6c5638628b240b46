"""Every input edge: a bad scenario file, option, fault spec, output folder or robot file ends
with exit code 2 and one line on stderr naming where and the field (never a traceback);
a run that diverges is reported as such; the CLI's help lists the fault kinds."""
import json
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from codegen.__main__ import main as codegen_main
from ftc_core.cli import main
from ftc_core.scenario import DIVERGENCE_MARGIN, KIND_FIELDS, MAX_TICKS, divergence

ROOT = Path(__file__).resolve().parents[1]
ED7220C = (ROOT / "codegen" / "robots" / "ed7220c.toml").read_text()
BASE = """title = "edge"
robot = "ed7220c"
duration = 3.0
dt = 0.001
[reference]
elbow = { type = "hold", value = 0.5 }
"""


def fault(**fields) -> str:
    body = {"type": "actuator", "joint": "elbow", "kind": "abrupt", "t0": 1.0, "magnitude": 2.0, **fields}
    return "[[faults]]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in body.items() if v is not None)


def sensor(**fields) -> str:
    return fault(**{"type": "sensor", "encoder": "primary", "kind": "offset", "magnitude": 0.3, **fields})


# (id, file text or bytes, extra argv, where the message starts, the field it names)
SCENARIO_FILES = [
    ("binary file", b"\x89PNG\r\n\x1a\n\x00\xff", [], "{file}: not valid TOML: not UTF-8", None),
    ("NUL bytes", b"title = 1\x00\x00", [], "{file}: not valid TOML", None),
    ("run too long", BASE.replace("duration = 3.0", "duration = 1e9"), [], "{file}", "duration"),
    ("ticks too many", BASE.replace("dt = 0.001", f"dt = 1e-5").replace("duration = 3.0", "duration = 3.0"),
     [], "{file}", "duration"),
    ("period too short", BASE.replace("dt = 0.001", "dt = 1e-12"), [], "{file}", "dt"),
    ("period too long", BASE.replace("dt = 0.001", "dt = 0.5"), [], "{file}", "dt"),
    ("coarse encoder", BASE + "[sensing]\ncounts_per_degree = 1e-300\n", [], "{file}: sensing", "counts_per_degree"),
    ("fine encoder", BASE + "[sensing]\ncounts_per_degree = 1e9\n", [], "{file}: sensing", "counts_per_degree"),
    ("noise", BASE + "[sensing]\nnoise_std = 1e300\n", [], "{file}: sensing", "noise_std"),
    ("velocity noise", BASE + "[sensing]\nvelocity_noise_std = 100.0\n", [], "{file}: sensing", "velocity_noise_std"),
    ("seed", BASE + "[sensing]\nseed = 1.5\n", [], "{file}: sensing", "seed"),
    ("negative seed", BASE + "[sensing]\nseed = -1\n", [], "{file}: sensing", "seed"),
    ("threshold", BASE + "[controller]\nthreshold = 10.0\n", [], "{file}: controller", "threshold"),
    ("bandwidth", BASE + "[controller]\nbandwidth = 1e9\n", [], "{file}: controller", "bandwidth"),
    ("growth on abrupt", BASE + fault(growth="ramp"), [], "{file}: faults[0]", "growth"),
    ("period on abrupt", BASE + fault(period=1.0), [], "{file}: faults[0]", "period"),
    ("intervals on incipient", BASE + fault(kind="incipient", intervals=[[1, 2]]), [], "{file}: faults[0]",
     "intervals"),
    ("magnitude on stuck", BASE + sensor(kind="stuck"), [], "{file}: faults[0]", "magnitude"),
    ("duty on offset", BASE + sensor(duty=0.5), [], "{file}: faults[0]", "duty"),
    ("actuator magnitude", BASE + fault(magnitude=1e4), [], "{file}: faults[0]", "magnitude"),
    ("loe magnitude", BASE + fault(kind="loe", magnitude=1.0), [], "{file}: faults[0]", "magnitude"),
    ("sensor offset", BASE + sensor(magnitude=100.0), [], "{file}: faults[0]", "magnitude"),
    ("sensor gain", BASE + sensor(kind="gain", magnitude=-2.0), [], "{file}: faults[0]", "magnitude"),
    ("sensor drift", BASE + sensor(kind="drift", magnitude=1e3), [], "{file}: faults[0]", "magnitude"),
    ("offset without magnitude", BASE + sensor(magnitude=None), [], "{file}: faults[0]", "magnitude"),
    ("spike period below dt", BASE + sensor(kind="spikes", period=1e-4), [], "{file}: faults[0]", "period"),
    ("unknown robot", BASE.replace('"ed7220c"', '"sin"'), [], "{file}", "robot"),
    ("robot folder", BASE.replace('"ed7220c"', '"./nowhere"'), [], "{file}", "robot"),
]
CLI = [   # (id, argv, where the message starts, field)
    ("fault magnitude", ["--fault", "actuator:shoulder:abrupt:t=1:mag=1e4"], "--fault", "magnitude"),
    ("fault field of another kind", ["--fault", "actuator:elbow:abrupt:t=1:mag=2:growth=ramp"], "--fault", "growth"),
    ("fault kind", ["--fault", "sensor:waist:primary:flicker:t=1"], "--fault", "kind"),
    ("fault twice", ["--fault", "actuator:elbow:abrupt:t=1:mag=2"] * 2, "--fault", None),
    ("compare axis twice", ["--compare", "ftc=on,off", "--compare", "ftc=on"], "--compare 'ftc=on'", "ftc"),
    ("compare value twice", ["--compare", "ftc=on,on"], "--compare", "ftc"),
    ("compare ftc and adapt_f", ["--compare", "ftc=on,off", "--compare", "adapt_f=on,off"], "--compare", "adapt_f"),
    ("compare controller with a sensor fault",
     ["--compare", "loop=controller", "--fault", "sensor:waist:primary:offset:t=1:mag=0.3"], "--compare", "loop"),
    ("sensor fault nowhere", ["--compare", "faults=off", "--fault", "actuator:elbow:abrupt:t=1:mag=2"],
     "--fault", None),
    ("replace without faults", ["--replace-faults"], "--replace-faults", None),
    ("out under a file", ["--out", "/dev/null/x"], "--out /dev/null/x", None),
    ("out is a file", ["--out", "{file}"], "--out", None),
]
ROBOTS = [   # (id, edit of the ED-7220C file, field)
    ("mass", ("mass = 6.0", "mass = 1e300"), "mass"),
    ("inertia", ("inertia = [0.02, 0.03, 0.02,", "inertia = [2e4, 3e4, 2e4,"), "inertia"),
    ("length", ("a = 0.022", "a = 100.0"), "a"),
    ("com", ("com = [-0.022, 0.05, 0.0]", "com = [-0.022, 50.0, 0.0]"), "com"),
    ("tau_max", ("tau_max = 15.0", "tau_max = 1e9"), "tau_max"),
    ("gravity", ("gravity = [0.0, 0.0, -9.81]", "gravity = [0.0, 0.0, -1e4]"), "gravity"),
    ("robot named sin", ('name = "ed7220c"', 'name = "sin"'), "name"),
    ("joint named exp", ('name = "waist"', 'name = "exp"'), "name"),
    ("joint named casadi_f", ('name = "waist"', 'name = "casadi_f"'), "name"),
]


def _one_line_error(capsys, start: str, field) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith(start), err
    if field is not None:
        assert f"field {field!r}:" in err, err
    return err


@pytest.mark.parametrize("text, argv, start, field", [r[1:] for r in SCENARIO_FILES], ids=[r[0] for r in SCENARIO_FILES])
def test_bad_scenario_files(tmp_path, capsys, text, argv, start, field):
    path = tmp_path / "bad.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet", *argv]) == 2
    _one_line_error(capsys, start.format(file=path), field)
    assert not (tmp_path / "o").exists()          # nothing written before the input is known good


@pytest.mark.parametrize("argv, start, field", [r[1:] for r in CLI], ids=[r[0] for r in CLI])
def test_bad_options(tmp_path, capsys, argv, start, field):
    path = tmp_path / "edge.toml"
    path.write_text(BASE)
    afile = tmp_path / "a-file"
    afile.write_text("")
    argv = [a.replace("{file}", str(afile)) for a in argv]
    out = [] if "--out" in argv else ["--out", str(tmp_path / "o")]
    assert main(["run", str(path), "--quiet", *out, *argv]) == 2
    _one_line_error(capsys, start, field)


@pytest.mark.parametrize("edit, field", [r[1:] for r in ROBOTS], ids=[r[0] for r in ROBOTS])
def test_bad_robot_files(tmp_path, capsys, edit, field):
    old, new = edit
    assert old in ED7220C
    path = tmp_path / "robot.toml"
    path.write_text(ED7220C.replace(old, new, 1))
    assert codegen_main([str(path), "--out", str(tmp_path / "g"), "--quiet"]) == 2
    _one_line_error(capsys, f"error: {path}: ", field)
    assert not (tmp_path / "g").exists()


def test_too_many_joints(tmp_path, capsys):
    last = ED7220C[ED7220C.rindex("[[joints]]"):]
    extra = "".join("\n" + last.replace('name = "wrist_roll"', f'name = "j{k}"') for k in range(35))
    path = tmp_path / "robot40.toml"
    path.write_text(ED7220C + extra)
    assert codegen_main([str(path), "--out", str(tmp_path / "g"), "--quiet"]) == 2
    assert "at most 8" in _one_line_error(capsys, f"error: {path}: top level", "joints")


def test_binary_robot_file(tmp_path, capsys):
    path = tmp_path / "robot.toml"
    path.write_bytes(b"\x7fELF\x02\x01\x01\x00\xff\xfe")
    assert codegen_main([str(path), "--out", str(tmp_path / "g")]) == 2
    _one_line_error(capsys, f"error: {path}: not valid TOML", None)


def test_report_options(tmp_path, capsys):
    assert main(["report", "--out", str(tmp_path / "r"), "--readme", str(tmp_path / "no.md")]) == 2
    _one_line_error(capsys, f"--readme {tmp_path / 'no.md'}: cannot read", None)
    (tmp_path / "plain.md").write_text("# no markers\n")
    assert main(["report", "--out", str(tmp_path / "r"), "--readme", str(tmp_path / "plain.md")]) == 2
    _one_line_error(capsys, f"--readme {tmp_path / 'plain.md'}: no results markers", None)
    assert main(["report", "--out", str(tmp_path / "r"), "--only", "fig99"]) == 2
    _one_line_error(capsys, "unknown scenario 'fig99'", None)


def test_the_run_size_limit_is_the_documented_one():
    assert MAX_TICKS == 100_000
    assert f"{MAX_TICKS:,}".replace(",", " ") in (ROOT / "docs" / "scenarios.md").read_text().replace(",", " ")


def test_errors_never_print_a_traceback_from_the_command_line(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_bytes(b"\xff\xfe\x00binary")
    proc = subprocess.run([sys.executable, "-m", "ftc_core.cli", "run", str(path)], capture_output=True,
                          text=True, cwd=tmp_path, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


# --- divergence --------------------------------------------------------------------------------

def test_divergence_is_the_first_non_finite_or_far_out_tick():
    t = np.arange(6) * 0.1
    x = np.zeros((6, 6))                                     # two joints: [q, qd, z]
    lo, hi = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    result = SimpleNamespace(t=t, x=x, q=x[:, :2])
    assert divergence(result, ("a", "b"), lo, hi) is None
    x[4, 1] = hi[1] + DIVERGENCE_MARGIN + 0.01               # joint b far out at 0.4 s
    x[5, 3] = math.nan                                       # b's velocity NaN at 0.5 s
    assert divergence(result, ("a", "b"), lo, hi)["time"] == pytest.approx(0.4)
    assert divergence(result, ("a", "b"), lo, hi)["joint"] == "b"
    x[4, 1] = hi[1] + DIVERGENCE_MARGIN - 0.01               # within the margin: not yet
    got = divergence(result, ("a", "b"), lo, hi)
    assert got["time"] == pytest.approx(0.5) and got["joint"] == "b" and "not finite" in got["reason"]


def test_a_diverged_run_is_reported_not_measured(tmp_path, capsys):
    """A 400 N m shoulder fault (10 tau_max, the largest allowed) throws the arm out of its range."""
    path = tmp_path / "edge.toml"
    path.write_text(BASE)
    out = tmp_path / "o"
    argv = ["run", str(path), "--out", str(out), "--fault", "actuator:shoulder:abrupt:t=1:mag=400",
            "--compare", "ftc=on", "--check"]
    assert main(argv) == 1                                   # --check fails on a diverged run
    err = capsys.readouterr().err
    assert "DIVERGED at t = 1.0" in err and "Traceback" not in err
    v = json.loads((out / "metrics.json").read_text())["variants"]["ftc=on"]
    assert v["diverged"] is True and 1.0 < v["divergence"]["time"] < 1.2 and v["divergence"]["joint"] == "shoulder"
    assert v["joints"] == {}                                 # nothing that could read as recovered or never
    assert main(argv[:-1]) == 0


def test_diverged_variants_fail_their_claims():
    from ftc_core import metrics

    data = {"variants": {"a": {"diverged": True, "divergence": {"time": 1.0}, "joints": {}}}}
    got = metrics.evaluate_claims([dict(text="", variant="a", joint="elbow", metric="recovery_time", never=True)], data)
    assert got[0]["passed"] is False and got[0]["diverged"] and got[0]["value"] is None


# --- the command line itself -------------------------------------------------------------------

def test_help_lists_every_fault_kind_with_its_fields(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = capsys.readouterr().out
    for kind_of, kinds in KIND_FIELDS.items():
        assert f"--fault {kind_of}:" in text
        for kind, fields in kinds.items():
            line = next(l for l in text.splitlines() if l.split()[:1] == [kind])
            assert all(f in line for f in fields), line
    assert "--replace-faults" in text and "--version" not in text


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and capsys.readouterr().out.startswith("ftc 0.1.0")


def test_replace_faults_runs_only_the_command_line_ones(tmp_path):
    from ftc_core.scenario import load

    sc = load("fig10", extra_faults=["actuator:waist:abrupt:t=2:mag=3"], replace_faults=True)
    assert {f.describe() for v in sc.variants for f in v.faults} == {"actuator waist abrupt 3 N m at 2 s"}
    assert sc.modified and all(len(v.faults) in (0, 1) for v in sc.variants)
    sc = load("fig15", compare=["ftc=on"], extra_faults=["sensor:elbow:backup:stuck:t=2"], replace_faults=True)
    assert [f.describe() for f in sc.variants[0].faults] == ["sensor elbow backup stuck at 2 s"]


def test_replace_faults_drops_the_variants_that_name_file_faults(capsys):
    """fig15's faulty variants each name a file fault by id: none is left to take the new one."""
    assert main(["run", "fig15", "--fault", "sensor:elbow:backup:stuck:t=2", "--replace-faults"]) == 2
    assert "--replace-faults dropped" in _one_line_error(capsys, "--fault 'sensor:elbow:backup:stuck:t=2': no variant", None)


def test_compare_labels_say_how_each_variant_runs():
    from ftc_core.scenario import load

    sc = load("fig10", compare=["ftc=on,off", "friction=off"])
    got = {v.label: (v.flags["adapt_f"], v.flags["sensor_ftc"], v.friction) for v in sc.variants}
    assert got == {"ftc=on friction=off": (True, True, False), "ftc=off friction=off": (False, False, False)}


def test_skipped_claims_print_no_value(tmp_path, capsys):
    assert main(["run", "fig14", "--out", str(tmp_path), "--quiet", "--compare", "ftc=on,off"]) == 0
    lines = [l for l in capsys.readouterr().out.splitlines() if l.strip().startswith("skipped")]
    assert lines and all(l.endswith("[not checked: --fault or --compare changed the scenario]") for l in lines)
