"""The paper's scenarios (scenarios/*.toml): every one loads and runs, and every claim it states
holds, checked from its metrics.json; bad files fail with one line naming the file and field."""
import json
import math

import numpy as np
import pytest

from ftc_core import locate, metrics, scenario
from ftc_core.faults import ActuatorFault
from ftc_core.scenario import ScenarioError, builtin_names, compare_variants, load, parse_fault_spec
from ftc_core.sensor_faults import SensorFault

PAPER = [f"fig{k}" for k in range(10, 19)]
SCENARIOS = builtin_names()          # the paper's, and ours (loe)
CLAIMS = [(name, k) for name in SCENARIOS for k in range(len(load(name).claims))]
TAU_MAX = {"waist": 15.0, "shoulder": 40.0, "elbow": 20.0, "wrist_pitch": 5.0, "wrist_roll": 2.0}


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    """Every built-in scenario run once; its metrics.json written and read back."""
    out = tmp_path_factory.mktemp("metrics")
    data = {}
    for name in SCENARIOS:
        sc = load(name)
        path = out / f"{name}.json"
        path.write_text(json.dumps(metrics.compute(sc, scenario.run(sc)), allow_nan=False))
        data[name] = json.loads(path.read_text())
    return data


def test_every_result_of_section_4_has_a_scenario_that_states_its_claims():
    assert set(PAPER) <= set(builtin_names())
    for name in PAPER:
        sc = load(name)
        assert sc.paper["figure"] == f"Fig {name[3:]}" and sc.paper["shows"] and sc.paper["differences"]
        assert len(sc.claims) >= 5, name
        if name != "fig15":         # fig15: one variant per fault, each judged on its own
            assert any("versus" in c for c in sc.claims), f"{name}: no claim compares variants"


def test_fault_magnitudes_are_within_the_arms_torque_limits():
    """Additive actuator faults are at most half of tau_max (ours: 30 %)."""
    for name in SCENARIOS:
        for f in load(name).faults:
            if not f.is_sensor and f.model.kind != "loe":
                assert 0 < abs(f.model.magnitude) <= 0.5 * TAU_MAX[f.joint], (name, f.describe())


@pytest.mark.parametrize("name, k", CLAIMS, ids=[f"{n}-claim{k}" for n, k in CLAIMS])
def test_claim_holds(measured, name, k):
    claim = load(name).claims[k]
    result = metrics.evaluate_claims([claim], measured[name])[0]
    if "known_issue" in claim:
        if result["passed"]:
            pytest.fail(f"{name}: '{claim['text']}' now holds ({result['value']}): remove its known_issue")
        pytest.xfail(claim["known_issue"])
    assert result["passed"], f"{name}: {claim['text']}: measured {result['value']}"


def test_metrics_json_has_every_field_for_every_variant_and_joint(measured):
    for name, data in measured.items():
        for label, v in data["variants"].items():
            assert set(v["joints"]) == {"waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll"}
            for joint, m in v["joints"].items():
                assert set(m) == set(metrics.JOINT_METRICS), (name, label, joint)
                assert m["peak_torque"] <= TAU_MAX[joint] + 1e-9


def test_a_correctly_isolated_sensor_fault_is_not_reported_unisolated(measured):
    """`unisolated` means a disagreement the tick could not blame on either encoder: after the
    faulty encoder is latched, its disagreement is explained, so the flag must stay down."""
    checked = 0
    for name in ("fig15", "fig16", "fig17", "fig18"):
        for label, v in measured[name]["variants"].items():
            for joint in v["fault_joints"]["sensor"]:
                m = v["joints"][joint]
                if v["sensor_ftc"] and m["isolated_encoder"] is not None:
                    assert m["unisolated"] is False, (name, label, joint)
                    checked += 1
    assert checked >= 7      # fig15 spikes and offset, fig16 three variants, fig18 two (drifts stay unisolated)


# --- metric definitions ------------------------------------------------------------------------

def test_recovery_time_is_the_worst_return_into_the_band_over_the_fault_edges():
    t = np.arange(0.0, 10.0, 0.01)
    e = np.zeros_like(t)
    e[(t >= 2.0) & (t < 2.3)] = 1.0          # edge at 2 s: back at 2.3 s
    e[(t >= 5.0) & (t < 5.5)] = -1.0         # edge at 5 s: back at 5.5 s
    assert metrics.recovery_time(t, e, np.array([2.0, 5.0]), 0.5) == pytest.approx(0.5)
    assert metrics.recovery_time(t, e, np.array([2.0]), 0.5) == pytest.approx(3.5)   # one edge: the last exit
    assert metrics.recovery_time(t, np.zeros_like(t), np.array([2.0]), 0.5) == 0.0
    e[t >= 9.0] = 1.0                                                                 # still out at the end
    assert math.isnan(metrics.recovery_time(t, e, np.array([2.0, 5.0]), 0.5))
    e[t >= 9.0] = 0.0
    e[(t >= 4.0) & (t < 5.0)] = 1.0          # out until the next edge: never recovered from the first
    assert math.isnan(metrics.recovery_time(t, e, np.array([2.0, 5.0]), 0.5))


def test_fault_edges_are_every_switch_on_and_off():
    sc = load("fig11")
    variant = next(v for v in sc.variants if v.label == "ftc")
    t = np.arange(0.0, 10.0, 1e-3)
    assert metrics.fault_edges(variant, t) == pytest.approx([3, 4, 5, 6, 7, 8, 9], abs=1e-9)
    assert metrics.fault_edges(next(v for v in sc.variants if v.label == "fault-free"), t).size == 0


def test_claims_compare_ratios_bounds_equality_and_never():
    data = {"variants": {"a": {"joints": {"elbow": {"x": 4.0, "y": None, "s": "primary"}}},
                         "b": {"joints": {"elbow": {"x": 1.0, "y": 2.0, "s": "backup"}}}}}
    claims = [dict(text="", variant="a", versus="b", joint="elbow", metric="x", min=3.0),
              dict(text="", variant="a", joint="elbow", metric="x", max=3.0),
              dict(text="", variant="a", joint="elbow", metric="y", never=True),
              dict(text="", variant="b", joint="elbow", metric="y", never=True),
              dict(text="", variant="a", joint="elbow", metric="s", equals="primary"),
              dict(text="", variant="c", joint="elbow", metric="x", max=1.0)]
    got = metrics.evaluate_claims(claims, data)
    assert [c["passed"] for c in got] == [True, False, True, False, True, None]
    assert got[0]["value"] == 4.0


# --- fault specs and variants ------------------------------------------------------------------

def test_one_fault_parser_for_files_and_the_command_line(tmp_path):
    """A --fault spec and the equivalent [[faults]] table give the same fault."""
    spec = "actuator:elbow:intermittent:t=2:mag=5:period=1:duty=0.25"
    assert parse_fault_spec(spec) == {"type": "actuator", "joint": "elbow", "kind": "intermittent", "t0": 2.0,
                                      "magnitude": 5.0, "period": 1.0, "duty": 0.25}
    path = _write(tmp_path, FAULTLESS + '[[faults]]\ntype = "actuator"\njoint = "elbow"\nkind = "intermittent"\n'
                                        't0 = 2.0\nmagnitude = 5.0\nperiod = 1.0\nduty = 0.25\n')
    from_file = load(path).faults[0].model
    from_cli = load(_write(tmp_path, FAULTLESS, "b.toml"), extra_faults=[spec]).faults[0].model
    assert from_file == from_cli == ActuatorFault(2, "intermittent", 2.0, 5.0, period=1.0, duty=0.25)
    sensor = load(path, extra_faults=["sensor:waist:backup:drift:t=1:mag=0.05"]).faults[1].model
    assert sensor == SensorFault(0, "backup", "drift", 1.0, 0.05)


def test_command_line_faults_join_every_faulty_variant_but_not_the_fault_free_ones(tmp_path):
    text = FAULTLESS + '[[variants]]\nlabel = "on"\n[[variants]]\nlabel = "clean"\nfaults = false\n'
    sc = load(_write(tmp_path, text), extra_faults=["actuator:elbow:abrupt:t=1:mag=2"])
    assert [len(v.faults) for v in sc.variants] == [1, 0]


def test_command_line_sensor_faults_go_only_to_variants_with_encoders():
    sc = load("fig10", extra_faults=["sensor:waist:primary:offset:t=5:mag=0.3"])
    count = {v.label: len(v.faults) for v in sc.variants}
    assert count == {"ftc": 2, "no ftc": 2, "fault-free": 0, "ftc (measured velocity)": 1,
                     "no ftc (measured velocity)": 1, "fault-free (measured velocity)": 0}
    assert sc.modified and not load("fig10").modified        # its claims are then not checked


def test_compare_makes_the_product_of_the_switches(tmp_path):
    tables = compare_variants(["ftc=on,off", "friction=on,off"])
    assert [t["label"] for t in tables] == ["ftc=on friction=on", "ftc=on friction=off",
                                             "ftc=off friction=on", "ftc=off friction=off"]
    assert tables[3] == {"label": "ftc=off friction=off", "adapt_f": False, "sensor_ftc": False, "friction": False}
    sc = load(_write(tmp_path, FAULTLESS), compare=["ftc=on,off"])
    assert [(v.flags["adapt_f"], v.flags["sensor_ftc"]) for v in sc.variants] == [(True, True), (False, False)]
    off = load(_write(tmp_path, FAULTLESS), compare=["friction=off"]).variants[0]
    assert not off.friction and not off.flags["friction_comp"]      # friction ignored: in the model too


# --- bad scenarios -----------------------------------------------------------------------------

FAULTLESS = """title = "test"
robot = "ed7220c"
duration = 5.0
dt = 0.001
[reference]
elbow = { type = "move", start = 0.8, target = 1.0, t0 = 1.0, duration = 2.0 }
"""
FAULT = """[[faults]]
type = "actuator"
joint = "elbow"
kind = "abrupt"
t0 = 2.0
magnitude = 5.0
"""
GOOD = FAULTLESS + FAULT + '[[variants]]\nlabel = "ftc"\n'
CLAIM = '[[claims]]\ntext = "t"\nvariant = "ftc"\njoint = "elbow"\nmetric = "rms_error_after"\n'


def _write(tmp_path, text, name="a.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


BAD = [
    ("unknown joint", GOOD.replace('joint = "elbow"', 'joint = "elbw"'),
     "faults[0]: field 'joint': unknown joint 'elbw' (joints: waist, shoulder, elbow, wrist_pitch, wrist_roll)"),
    ("fault after the end", GOOD.replace("t0 = 2.0", "t0 = 9.0"),
     "faults[0]: field 't0': 9 s is not before the end of the run (duration 5 s)"),
    ("negative period", GOOD.replace("dt = 0.001", "dt = -0.001"), "field 'dt': must be > 0, got -0.001"),
    ("unknown top-level key", GOOD.replace("duration = 5.0", "duration = 5.0\ndurtion = 5.0"),
     "unknown key 'durtion'"),
    ("unknown fault key", GOOD.replace("magnitude = 5.0", "magnitud = 5.0"), "faults[0]: unknown key 'magnitud'"),
    ("missing field", GOOD.replace("magnitude = 5.0\n", ""), "faults[0]: field 'magnitude': missing"),
    ("wrong type", GOOD.replace("duration = 5.0", 'duration = "five"'),
     "field 'duration': must be a number, got string 'five'"),
    ("bad kind", GOOD.replace('kind = "abrupt"', 'kind = "sudden"'), "faults[0]: field 'kind': must be one of"),
    ("model check", GOOD.replace('kind = "abrupt"', 'kind = "intermittent"\nduty = 2.0'),
     "faults[0]: field 'duty': must be in (0, 1], got 2.0"),
    ("unknown robot", GOOD.replace('robot = "ed7220c"', 'robot = "ed7221"'),
     "field 'robot': unknown robot 'ed7221' (robots: ed7220c, ur5;"),
    ("reference joint", GOOD.replace("elbow = { type", "elbw = { type"), "reference: field 'elbw': unknown joint"),
    ("reference field", GOOD.replace("duration = 2.0 }", "duration = -2.0 }"),
     "reference.elbow: field 'duration': must be > 0"),
    ("reference type", GOOD.replace('type = "move"', 'type = "jump"'), "reference.elbow: field 'type': must be one of"),
    ("reference range", GOOD.replace("target = 1.0", "target = 3.0"),
     "reference.elbow: leaves the joint range [-2.2689, 2.2689] rad"),
    ("reference speed", GOOD.replace("target = 1.0", "target = 2.2").replace("duration = 2.0 }", "duration = 0.5 }"),
     "reference.elbow: exceeds the joint's speed limit qd_max = 1 rad/s"),
    ("variant fault id", GOOD + 'faults = ["nope"]\n', "variants[0]: field 'faults': unknown fault id 'nope'"),
    ("sensor fault without encoders", FAULTLESS + '[[faults]]\ntype = "sensor"\njoint = "waist"\nencoder = "primary"\n'
     'kind = "offset"\nt0 = 1.0\nmagnitude = 0.3\n[[variants]]\nlabel = "x"\nloop = "controller"\n',
     "variants[0]: field 'loop': 'controller' has no encoders to fault"),
    ("claim metric", GOOD + '[[claims]]\ntext = "t"\nvariant = "ftc"\njoint = "elbow"\nmetric = "rms"\nmax = 1.0\n',
     "claims[0]: field 'metric': unknown metric 'rms'"),
    ("claim variant", GOOD + '[[claims]]\ntext = "t"\nvariant = "off"\njoint = "elbow"\nmetric = "rms_error_after"\n'
     'max = 1.0\n', "claims[0]: field 'variant': unknown variant 'off' (variants: ftc)"),
    ("claim without a test", GOOD + '[[claims]]\ntext = "t"\nvariant = "ftc"\njoint = "elbow"\n'
     'metric = "rms_error_after"\n', "claims[0]: field 'min': a claim needs min, max, equals or never"),
    ("claim equals of another type", GOOD + CLAIM + 'equals = "a"\n',
     "claims[0]: field 'equals': must be a number, got string 'a'"),
    ("claim equals an unknown encoder", GOOD + CLAIM.replace("rms_error_after", "active_encoder") + 'equals = "spare"\n',
     "claims[0]: field 'equals': must be one of 'primary', 'backup', got 'spare'"),
    ("claim equals a number on a flag", GOOD + CLAIM.replace("rms_error_after", "unisolated") + "equals = 1\n",
     "claims[0]: field 'equals': must be true or false, got integer 1"),
    ("claim bound on an encoder", GOOD + CLAIM.replace("rms_error_after", "isolated_encoder") + "max = 1.0\n",
     "claims[0]: field 'max': metric 'isolated_encoder' is not a number (use equals or never)"),
    ("claim min above max", GOOD + CLAIM + "min = 1.0\nmax = 0.5\n",
     "claims[0]: field 'max': 0.5 is below min = 1: the claim can never hold"),
    ("claim equals and min", GOOD + CLAIM + "equals = 0\nmin = 1.0\n",
     "claims[0]: field 'equals': cannot be combined with min/max"),
    ("claim never and max", GOOD + CLAIM + "never = true\nmax = 1.0\n",
     "claims[0]: field 'never': cannot be combined with min/max"),
    ("claim never false", GOOD + CLAIM + "never = false\n", "claims[0]: field 'never': must be true, got false"),
    ("focus twice", GOOD.replace("dt = 0.001", 'dt = 0.001\nfocus = ["elbow", "elbow"]'),
     "field 'focus': lists a joint twice ('elbow')"),
    ("one-tick move", GOOD.replace("duration = 2.0 }", "duration = 0.001 }"),
     "reference.elbow: exceeds the joint's speed limit qd_max = 1 rad/s (qd_d = 375 rad/s at t = 1.0005 s)"),
    ("waypoints a tick apart", GOOD.replace('{ type = "move", start = 0.8, target = 1.0, t0 = 1.0, duration = 2.0 }',
                                            '{ type = "waypoints", times = [1.0, 1.001], positions = [0.0, 1.0] }'),
     "reference.elbow: exceeds the joint's speed limit qd_max = 1 rad/s (qd_d = 1875 rad/s at t = 1.0005 s)"),
    ("sinusoid between the ticks", GOOD.replace(
        '{ type = "move", start = 0.8, target = 1.0, t0 = 1.0, duration = 2.0 }',
        '{ type = "sinusoid", offset = 0.0, amplitude = 0.001, frequency = 500.0, phase = 1.5707963267948966 }'),
     "reference.elbow: exceeds the joint's speed limit qd_max = 1 rad/s (qd_d = -3.142 rad/s at t = 0.0005 s)"),
    ("bandwidth size", GOOD + "[controller]\nbandwidth = [60.0, 60.0]\n",
     "controller: field 'bandwidth': must be an array of 5 numbers, got array [60.0, 60.0]"),
    ("invalid TOML", GOOD + "duration = \n", "not valid TOML"),
]


@pytest.mark.parametrize("text, expected", [(t, e) for _, t, e in BAD], ids=[k for k, _, _ in BAD])
def test_a_bad_scenario_fails_with_one_line_naming_the_file_and_the_field(tmp_path, text, expected):
    path = _write(tmp_path, text, "bad.toml")
    with pytest.raises(ScenarioError) as info:
        load(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path)) and expected in message, message


def test_a_directory_is_not_a_scenario_file(tmp_path):
    with pytest.raises(ScenarioError, match=r"^\S+: is a directory, not a scenario file$"):
        load(tmp_path)


@pytest.mark.parametrize("edit, expected", [
    (lambda m: list(m), "manifest.json: must be a JSON object, got list"),
    (lambda m: {**m, "nq": 7}, "manifest.json: field 'nq': 7, but field 'joints' lists 5 joints"),
    (lambda m: {**m, "nx": 14}, "manifest.json: field 'nx': 14, but nq = 5 and nz = 5 make 2 nq + nz = 15"),
    (lambda m: {k: v for k, v in m.items() if k != "robot"}, "manifest.json: field 'robot': missing"),
    (lambda m: {**m, "joints": [{**j, "tau_max": "15"} for j in m["joints"]]},
     "manifest.json: field 'joints[0]': needs a name and the numbers q_min, q_max, qd_max, tau_max"),
    (lambda m: {**m, "plant": {"state": []}}, "manifest.json: field 'plant.state': must be the parts q, qd, z"),
])
def test_a_tampered_manifest_is_one_line_naming_it_and_the_field(tmp_path, edit, expected):
    """The manifest is checked for what the runtime reads, before anything indexes into it."""
    folder = tmp_path / "arm"
    folder.mkdir()
    manifest = json.loads((locate.model_roots()[-1] / "ed7220c" / "manifest.json").read_text())
    (folder / "manifest.json").write_text(json.dumps(edit(manifest)))
    path = _write(tmp_path, FAULTLESS.replace('robot = "ed7220c"', 'robot = "./arm"'), "bad.toml")
    with pytest.raises(ScenarioError) as info:
        load(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: field 'robot': {folder}/{expected}"), message
    assert message.endswith("regenerate it with `python -m codegen`)")


def test_good_scenario_loads(tmp_path):
    sc = load(_write(tmp_path, GOOD))
    assert sc.focus == (2,) and sc.variants[0].faults[0].model.magnitude == 5.0
    assert load("fig10").name == "fig10"


@pytest.mark.parametrize("spec, expected", [
    ("actuator:elbw:abrupt:t=1:mag=2", "field 'joint': unknown joint 'elbw'"),
    ("actuator:elbow:abrupt:t=x", "field 't0': must be a number, got 'x'"),
    ("actuator:elbow:abrupt:t=9:mag=1", "field 't0': 9 s is not before the end"),
    ("actuator:elbow:t=1:mag=1", "expected type:joint:kind:key=value"),
    ("sensor:waist:middle:offset:t=1:mag=0.3", "field 'encoder': must be one of 'primary', 'backup'"),
    ("motor:elbow:abrupt:t=1", "must start with 'actuator:' or 'sensor:'"),
    ("actuator:elbow:abrupt:t=1:mag=1:colour=3", "unknown key 'colour'"),
])
def test_bad_fault_specs_name_the_spec_and_the_field(tmp_path, spec, expected):
    with pytest.raises(ScenarioError) as info:
        load(_write(tmp_path, FAULTLESS), extra_faults=[spec])
    assert str(info.value).startswith(f"--fault {spec!r}") and expected in str(info.value), str(info.value)


@pytest.mark.parametrize("spec", ["ftc", "colour=on,off", "ftc=maybe", "loop=tick,fast"])
def test_bad_compare_specs_fail(spec):
    with pytest.raises(ScenarioError, match="--compare"):
        compare_variants([spec])
