"""The fault-kind seam (ftc_core/fault_kinds.py): a kind is one registered class.

- the shipped kinds' profiles, edges, describe texts, the shipped scenarios' faults and the
  campaigns' draws equal those recorded from main before the registry (fault_kinds_main.json);
- a kind defined here, in the test alone, loads from a scenario file and from --fault,
  simulates in both loops, and a campaign SPEC class of it validates and draws;
- no module of ftc_core/ but its registration types a kind's name.
"""
from __future__ import annotations

import ast
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from ftc_input import FieldError

from ftc_core import fault_kinds, metrics, scenario
from ftc_core.campaign import draw, spec
from ftc_core.fault_kinds import CampaignClass, Field
from ftc_core.faults import ACTUATOR, RHO_MAX, ActuatorFault, ActuatorKind, fault_arrays
from ftc_core.scenario import ScenarioError
from ftc_core.scenario.faults import Fault
from ftc_core.sensor_faults import SENSOR, SensorFault, SensorKind, sensor_arrays

ROOT = Path(__file__).resolve().parents[1]
RECORDED = Path(__file__).with_name("fault_kinds_main.json")


# --- behaviour unchanged: every shipped kind against main's recording ---------------------------

def _hash(*arrays) -> str:
    m = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        m.update(str(a.dtype).encode() + str(a.shape).encode() + a.tobytes())
    return m.hexdigest()


T = np.round(np.arange(0, 6001) * 1e-3, 12)     # the grid the scenarios use (k * dt)
T2 = np.arange(0.0, 6.0, 0.0007)
ACT = {
    "abrupt": dict(joint=1, kind="abrupt", t0=1.2345, magnitude=-3.7, t_end=4.1),
    "abrupt_inf": dict(joint=0, kind="abrupt", t0=0.0, magnitude=2.5),
    "incipient_exp": dict(joint=1, kind="incipient", t0=0.7, magnitude=4.2, time_constant=0.37),
    "incipient_ramp": dict(joint=2, kind="incipient", t0=0.7, magnitude=-1.3, growth="ramp", time_constant=1.9,
                           t_end=5.5),
    "intermittent": dict(joint=0, kind="intermittent", t0=0.3, magnitude=5.0, period=0.77, duty=0.31),
    "intermittent_iv": dict(joint=1, kind="intermittent", t0=0.5, magnitude=-2.0,
                            intervals=((0.5, 1.1), (2.0, 2.00049), (3.3, 5.0))),
    "loe": dict(joint=2, kind="loe", t0=2.0, magnitude=0.6, t_end=5.0),
}
SEN = {
    "offset": dict(joint=0, encoder="primary", kind="offset", t0=1.5, magnitude=0.3),
    "drift": dict(joint=1, encoder="backup", kind="drift", t0=0.9, magnitude=-0.02, t_end=4.4),
    "spikes": dict(joint=2, encoder="primary", kind="spikes", t0=1.1, magnitude=0.5, period=0.83, duty=0.07),
    "dropouts": dict(joint=0, encoder="backup", kind="dropouts", t0=0.2, period=0.61, duty=0.13),
    "stuck": dict(joint=1, encoder="primary", kind="stuck", t0=3.3, t_end=4.0),
    "gain": dict(joint=2, encoder="backup", kind="gain", t0=2.2, magnitude=0.05),
    "nan": dict(joint=0, encoder="primary", kind="nan", t0=4.5),
    "out_of_range": dict(joint=1, encoder="backup", kind="out_of_range", t0=0.01, magnitude=50.0),
}


def record() -> dict:
    """What the recording holds (this function, run on main at 77c2e97, wrote it)."""
    out = {}
    for grid_name, grid in (("t", T), ("t2", T2)):
        for name, kw in ACT.items():
            f = ActuatorFault(**kw)
            out[f"actuator/{name}/{grid_name}/profile"] = _hash(f.profile(grid))
            out[f"actuator/{name}/{grid_name}/arrays"] = _hash(*fault_arrays([f], grid, 3))
        out[f"actuator/all/{grid_name}/arrays"] = _hash(*fault_arrays(
            [ActuatorFault(**kw) for kw in ACT.values()] + [ActuatorFault(2, "loe", 1.0, 0.9)], grid, 3))
        for name, kw in SEN.items():
            f = SensorFault(**kw)
            s = sensor_arrays([f], grid, 3)
            out[f"sensor/{name}/{grid_name}/active"] = _hash(f.active(grid))
            out[f"sensor/{name}/{grid_name}/arrays"] = _hash(s.gain, s.offset, s.stuck, s.invalid)
        s = sensor_arrays([SensorFault(**kw) for kw in SEN.values()]
                          + [SensorFault(2, "backup", "gain", 1.0, 0.1)], grid, 3)
        out[f"sensor/all/{grid_name}/arrays"] = _hash(s.gain, s.offset, s.stuck, s.invalid)

    class V:
        faults = ()
    for name, kw in list(ACT.items()) + list(SEN.items()):
        model = (ActuatorFault if "encoder" not in kw else SensorFault)(**kw)
        fault = Fault(name, "elbow", model)
        v = V()
        v.faults = (fault,)
        out[f"describe/{name}"] = fault.describe()
        out[f"edges/{name}"] = _hash(fault.active(T), metrics.fault_edges(v, T))
    for p in sorted(Path("scenarios").rglob("*.toml")):       # run from the checkout's root
        sc = scenario.load(p)
        out[f"scenario/{p}"] = repr([(f.id, f.joint, f.model, f.describe()) for f in sc.faults])
    for p in sorted(Path("campaigns").glob("*.toml")):
        c = spec.load(p)
        key = f"campaign/{p}"
        out[f"{key}/describe"] = json.dumps(spec.describe(c), sort_keys=True, default=str)
        out[f"{key}/classes"] = repr(c.classes)
        runs = [draw.draw(c, c.seed, i) for i in range(300)]
        out[f"{key}/draws"] = hashlib.sha256(repr([(r.fault_class, r.joint, r.encoder, r.onset, r.magnitude, r.extra,
                                                    r.fault(c)) for r in runs]).encode()).hexdigest()
    out["kinds_help"] = scenario.kinds_help()
    return out


# Entries that go through libm's exp (the exponential incipient growth, and the sum of all
# actuator faults, which holds it): their last bits depend on the machine's libm code path
# (seen with glibc's FMA/AVX2 paths off), so they are checked against the closed form and
# the composition instead of the recording's hash.
LIBM_KEYS = {f"actuator/{name}/{grid}/{what}" for name in ("incipient_exp",) for grid in ("t", "t2")
             for what in ("profile", "arrays")} | {"actuator/all/t2/arrays", "actuator/all/t/arrays"}


def test_shipped_kinds_are_bit_for_bit_what_main_recorded(monkeypatch):
    monkeypatch.chdir(ROOT)
    recorded = json.loads(RECORDED.read_text())
    now = record()
    assert sorted(now) == sorted(recorded)
    differ = [k for k in recorded if k not in LIBM_KEYS and now[k] != recorded[k]]
    assert not differ, differ


@pytest.mark.parametrize("grid", [T, T2])
def test_the_exponential_growth_is_its_closed_form_and_faults_add_up(grid):
    kw = ACT["incipient_exp"]
    expected = np.where(grid >= kw["t0"], kw["magnitude"] * -np.expm1(-(grid - kw["t0"]) / kw["time_constant"]), 0.0)
    np.testing.assert_allclose(ActuatorFault(**kw).profile(grid), expected, rtol=1e-15, atol=1e-15 * abs(kw["magnitude"]))
    faults = [ActuatorFault(**k) for k in ACT.values()] + [ActuatorFault(2, "loe", 1.0, 0.9)]
    additive, rho = fault_arrays(faults, grid, 3)
    parts = [fault_arrays([f], grid, 3) for f in faults]
    np.testing.assert_allclose(additive, sum(p[0] for p in parts), rtol=0, atol=1e-12)
    kept = np.prod([1 - p[1] for p in parts], axis=0)
    np.testing.assert_allclose(rho, np.minimum(1 - kept, RHO_MAX), rtol=0, atol=1e-12)


# --- the seam: two kinds defined here alone ----------------------------------------------------

class Ramp(ActuatorKind):
    """A torque ramping linearly to `magnitude` over `rise` seconds."""
    name = "ramp"
    fields = ("magnitude", Field("rise", "s", default=1.0, low=0.01, high=100.0, help_unit=True))
    campaign = CampaignClass(unit="tau_max", high=1.0, ranges={"rise": (0.2, 0.8)})

    def check(self, fault, bad):
        super().check(fault, bad)
        if not fault.rise > 0:
            raise bad("rise", "must be > 0", fault.rise)

    def profile(self, fault, t, elapsed):
        return np.minimum(elapsed / fault.rise, 1.0)


class ScaleDrift(SensorKind):
    """The reading's gain drifts by `rate` per second from t0."""
    name = "scale_drift"
    fields = (Field("rate", "1/s", default=0.0, low=-1.0, high=1.0, help_unit=True),)
    campaign = CampaignClass(ranges={"rate": (0.01, 0.05)})

    def apply(self, fault, t, on, out, col):
        out.gain[on, col] *= 1 + fault.rate * (t[on] - fault.t0)


@pytest.fixture
def new_kinds():
    ACTUATOR.register(Ramp)
    SENSOR.register(ScaleDrift)
    try:
        yield
    finally:
        ACTUATOR.unregister("ramp")
        SENSOR.unregister("scale_drift")


SCENARIO = """
title = "a kind defined in a test"
robot = "ed7220c"
duration = 2.0
dt = 0.001
focus = ["elbow"]
[reference]
elbow = { type = "hold", value = 0.8 }
[[faults]]
id = "ramp"
type = "actuator"
joint = "elbow"
kind = "ramp"
t0 = 0.5
magnitude = 3.0
rise = 0.4
[[faults]]
id = "scale"
type = "sensor"
joint = "elbow"
encoder = "primary"
kind = "scale_drift"
t0 = 1.0
rate = 0.02
[[variants]]
label = "controller"
loop = "controller"
faults = ["ramp"]
[[variants]]
label = "tick"
loop = "tick"
"""


def test_a_kind_defined_in_a_test_loads_and_simulates(new_kinds, tmp_path):
    path = tmp_path / "ramp.toml"
    path.write_text(SCENARIO)
    sc = scenario.load(path)
    ramp, scale = sc.faults
    assert ramp.model.kind == "ramp" and ramp.model.rise == 0.4 and ramp.model.params == (("rise", 0.4),)
    assert ramp.describe() == "actuator elbow ramp 3 N m at 0.5 s"
    assert scale.describe() == "sensor elbow primary scale_drift at 1 s" and scale.model.rate == 0.02
    runs = scenario.run(sc)
    t = runs[0].result.t[:-1]
    expected = np.where(t >= 0.5, 3.0 * np.minimum((t - 0.5) / 0.4, 1.0), 0.0)
    for r in runs:                                    # simulate (controller loop) and simulate_ftc (tick)
        assert r.diverged is None
        assert np.array_equal(r.result.fault_torque[:, 2], expected)
    tick = runs[1].result
    j, n = 2, len(sc.joints)
    gain = sensor_arrays([scale.model], t, n).gain[:, j]
    assert gain[t < 1.0].tolist() == [1.0] * int((t < 1.0).sum()) and gain[-1] == pytest.approx(1 + 0.02 * (t[-1] - 1))
    # the primary reads (1 + rate (t - t0)) q: 0.8 rad * 0.02/s * ~1 s = 16 mrad off at the end
    off = tick.y[-200:, j] - tick.y[-200:, n + j]
    assert 0.012 < np.mean(off) < 0.02
    edges = metrics.fault_edges(sc.variants[1], t)
    assert edges.tolist() == [0.5, 1.0]
    from ftc_core import plots
    assert plots.fault_edges([sc.variants[1]], t) == [(0.5, "on"), (1.0, "on")]


def test_a_new_kinds_fields_are_validated_by_the_loader(new_kinds, tmp_path):
    bad = {"rise = 0.4": "rise = 0.001", "rate = 0.02": "rate = 5.0", 'kind = "scale_drift"\n': 'kind = "offset"\n'}
    messages = []
    for old, new in bad.items():
        path = tmp_path / "bad.toml"
        path.write_text(SCENARIO.replace(old, new))
        with pytest.raises(ScenarioError) as info:
            scenario.load(path)
        messages.append(str(info.value))
    assert "field 'rise'" in messages[0] and ">= 0.01" in messages[0] and "\n" not in messages[0]
    assert "field 'rate'" in messages[1] and "<= 1" in messages[1]
    assert "field 'rate': does not apply to sensor kind 'offset' (only to 'scale_drift')" in messages[2]
    # --fault reads it too, and --help lists it
    sc = scenario.load("fig10", extra_faults=["actuator:elbow:ramp:t=2:mag=1:rise=0.5"], replace_faults=True)
    assert {f.describe() for f in sc.faults} == {"actuator elbow ramp 1 N m at 2 s"}
    assert "ramp          magnitude (mag) [N m], rise [s]" in scenario.kinds_help()
    assert ActuatorFault(0, "ramp", 1.0, 2.0).rise == 1.0            # its default
    with pytest.raises(FieldError) as info:
        fault_kinds.build(ActuatorFault, ACTUATOR, joint=0, kind="ramp", t0=1.0, magnitude=2.0, rise=-1.0)
    assert info.value.field == "rise" and info.value.message == "must be > 0, got -1.0"
    with pytest.raises(FieldError, match="'slope' is not a field of kind 'ramp'"):
        ActuatorFault(0, "ramp", 1.0, 2.0, params=(("slope", 1.0),))


CAMPAIGN = """
title = "new kinds"
robot = "ed7220c"
duration = 2.0
runs = 40
onset = [0.5, 1.0]
[motion]
hold = { weight = 1 }
[classes.actuator_ramp]
magnitude = [0.1, 0.2]
rise = [0.3, 0.6]
[classes.sensor_scale_drift]
weight = 2
"""


def test_a_campaign_class_of_a_new_kind_validates_and_draws(new_kinds, tmp_path):
    path = tmp_path / "new.toml"
    path.write_text(CAMPAIGN)
    c = spec.load(path)
    assert [k.name for k in c.classes] == ["actuator_ramp", "sensor_scale_drift"]
    assert c.classes[1].ranges == {"rate": (0.01, 0.05)} and c.classes[1].magnitude == ()
    assert spec.describe(c)["classes"]["actuator_ramp"]["unit"] == "tau_max"
    faults = [draw.draw(c, 7, i).fault(c) for i in range(40)]
    ramps = [f for f in faults if f is not None and f.kind == "ramp"]
    drifts = [f for f in faults if f is not None and f.kind == "scale_drift"]
    assert ramps and drifts and len(ramps) + len(drifts) + faults.count(None) == 40
    tau_max = c.limits["tau_max"]
    for f in ramps:
        assert 0.3 <= f.rise <= 0.6 and 0.1 <= abs(f.magnitude) / tau_max[f.joint] <= 0.2
        assert 0.5 <= f.t0 <= 1.0
    assert all(0.01 <= f.rate <= 0.05 for f in drifts)
    path.write_text(CAMPAIGN.replace("rise = [0.3, 0.6]", "rise = [0.3]"))
    with pytest.raises(spec.CampaignError, match=r"classes.actuator_ramp: field 'rise'"):
        spec.load(path)
    path.write_text(CAMPAIGN + "signed = true\n")
    with pytest.raises(spec.CampaignError, match=r"sensor_scale_drift has no sign"):
        spec.load(path)


# --- nobody else types a kind's name ------------------------------------------------------------

# string constants equal to a kind's name that mean something else
OTHER_MEANINGS = {
    ("campaign/metrics.py", "loe"): "the tick's rho block / FtcResult.loe",
    ("controller.py", "offset"): "the C layout's entry offset",
    ("robot.py", "offset"): "the plant state layout's entry offset",
    ("simulate.py", "offset"): "the C layout's entry offset; SensorArrays' column",
    ("simulate.py", "loe"): "the loop's rho input",
    ("simulate.py", "gain"): "SensorArrays' column",
    ("simulate.py", "stuck"): "SensorArrays' column",
    ("scenario/schema.py", "offset"): "the sinusoid's offset",
    ("trajectory.py", "offset"): "the sinusoid's offset",
    ("panel/form.py", "nan"): "TOML's nan",
}
REGISTRATIONS = ("faults.py", "sensor_faults.py")


def kind_names() -> set[str]:
    return {n for r in (ACTUATOR, SENSOR) for k in r for n in (k.name, f"{r.type}_{k.name}")}


def typed_names(source: str, names: set[str]) -> list[tuple[int, str]]:
    """(line, name) of every string constant (f-string parts too) equal to one of names."""
    return [(node.lineno, node.value) for node in ast.walk(ast.parse(source))
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names]


def test_no_module_but_its_registration_types_a_kind_name():
    names = kind_names()
    assert typed_names('x = f"{a}"\nif kind == "abrupt": pass\n', names) == [(2, "abrupt")]   # it can fail
    typed, registered = [], []
    for path in sorted((ROOT / "ftc_core").rglob("*.py")):
        rel = path.relative_to(ROOT / "ftc_core").as_posix()
        for line, name in typed_names(path.read_text(), names):
            if rel in REGISTRATIONS:
                registered.append(name)
            elif (rel, name) not in OTHER_MEANINGS:
                typed.append(f"ftc_core/{rel}:{line}: {name!r}")
    assert not typed, "kind names typed outside their registration: " + "; ".join(typed)
    # each shipped kind's name is typed once, in its class
    assert sorted(registered) == sorted(k.name for r in (ACTUATOR, SENSOR) for k in r)


def test_registry_refuses_a_kind_twice_and_unknown_shared_fields():
    with pytest.raises(ValueError, match="registered twice"):
        ACTUATOR.register(type("Again", (ActuatorKind,), {"name": "abrupt"}))
    with pytest.raises(ValueError, match="unknown shared field 'slope'"):
        SENSOR.register(type("Bad", (SensorKind,), {"name": "bad", "fields": ("slope",)}))
    assert "bad" not in SENSOR and math.isinf(SENSOR["offset"].campaign.rank) is False


def test_the_panel_lists_a_new_kind_and_its_fields(new_kinds, tmp_path):
    import tomllib

    from ftc_core.panel import form, layout

    choices = {c["if"]["filter_query"]: [o["value"] for o in c["options"]] for c in layout._kind_conditional()}
    assert choices['{type} eq "actuator"'][-1] == "ramp" and choices['{type} eq "sensor"'][-1] == "scale_drift"
    assert {"rise", "rate"} <= set(form.fault_columns()) and form.fault_columns()[-1] == "t_end"
    table = tomllib.loads(SCENARIO)
    base = {"loop": "tick", "friction": True, "friction_comp": True, "adapt_f": True, "adapt_rho": False,
            "sensor_ftc": True}
    back = form.scenario_table(form.form_fields(table, ("waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll"),
                                                base))
    assert back["faults"] == table["faults"]
    path = tmp_path / "panel.toml"
    path.write_text(form.toml_text(back))
    faults = scenario.load(path).faults                  # the file the panel saves and validates
    assert [f.model.kind for f in faults] == ["ramp", "scale_drift"] and faults[0].model.rise == 0.4
    assert faults[1].model.rate == 0.02
