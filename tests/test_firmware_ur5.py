"""The servo firmware for another robot, the imported UR5 (6 joints, make FW_ROBOT=ur5): its
default scenario is its shipped file; host SIL equal to ftc_core.simulate, sanitizers, ARM ELF
without double maths, qemu tracking like double, and its report (its figures over the
ED-7220C's budgets named, not tested against them)."""
from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from firmware_build import ARM_DIR, FLOAT_TRACKING, FW, HOST, fwtool, make, need_cross_toolchain, qemu, run_host

_runs = {}

# ---- another robot: the imported UR5 (6 joints), make FW_ROBOT=ur5 ------------------------------
# Its default scenario is its shipped scenarios/ur5/actuator_fault.toml (fwtool's docstring):
# the pan and elbow sinusoids about a working pose and a 45 N m elbow fault, here at 2 s.
UR5 = "ur5"
UR5_TOML = ROOT / "scenarios" / UR5 / "actuator_fault.toml"
UR5_LAWS = ["controller_step", "ftc_tick"]


@pytest.fixture(scope="module")
def ur5_build(tmp_path_factory):
    """The UR5's double host builds of both laws and its sanitizer build (one make -j2)."""
    out = tmp_path_factory.mktemp("firmware-ur5")
    make(out, f"FW_ROBOT={UR5}", f"{out}/{HOST['controller_step'][0]}", f"{out}/{HOST['ftc_tick'][0]}",
         f"{out}/san/ftc_fuzz")
    return out


@pytest.fixture(scope="module")
def ur5_arm(ur5_build):
    """The UR5's Cortex-M4F ELFs of both laws (each with make's no-double-maths check)."""
    need_cross_toolchain(ur5_build)
    make(ur5_build, f"FW_ROBOT={UR5}", "firmware-arm")
    make(ur5_build, f"FW_ROBOT={UR5}", "firmware-arm", "FW_LAW_KIND=ftc_tick")
    return ur5_build


def ur5_run(law: str):
    key = (UR5, law)
    if key not in _runs:
        _runs[key] = fwtool.simulate(3.0, law=law, robot=UR5)
    return _runs[key]


def test_ur5_default_scenario_is_its_shipped_file():
    """fwtool reads the UR5's scenario from its file (read here on its own with tomllib), the
    ED-7220C keeps its typed one, and a robot without a file is refused naming the file."""
    import tomllib

    raw = tomllib.loads(UR5_TOML.read_text())
    joints = [j["name"] for j in json.loads((ROOT / "generated" / UR5 / "manifest.json").read_text())["joints"]]
    expected, ramps = [], set()
    for name in joints:
        ref = raw["reference"].get(name, {"type": "hold", "value": 0.0})
        if ref["type"] == "hold":
            expected.append((ref["value"], 0.0, 0.0))
        else:
            assert ref["type"] == "sinusoid"
            expected.append((ref["offset"], ref["amplitude"], ref["frequency"]))
            ramps.add(ref["ramp"])
    fw = fwtool.firmware_scenario(UR5)
    assert fw["sinusoids"] == expected and {fw["ramp"]} == ramps
    assert any(a > 0 for _, a, _ in fw["sinusoids"])
    fault = next(f for f in raw["faults"] if f["type"] == "actuator")
    assert fw["fault"] == {"joint": joints.index(fault["joint"]), "kind": "abrupt", "t0": fwtool.FAULT_T0,
                           "magnitude": fault["magnitude"]}
    assert fwtool.firmware_scenario() is fwtool.ED7220C and fwtool.ED7220C["fault"]["magnitude"] == 5.0
    with pytest.raises(SystemExit, match=r"^fwtool: scenarios/nosuch/actuator_fault.toml: file: missing"):
        fwtool.firmware_scenario("nosuch")


@pytest.mark.parametrize("law", UR5_LAWS)
def test_ur5_host_build_equals_python_simulation(ur5_build, law, tmp_path):
    robot, params, result = ur5_run(law)
    assert robot.n == 6 and result.fault_torque[2000:, 2].min() == 45.0 and result.fault_torque[:2000].max() == 0
    scenario = tmp_path / "scenario.txt"
    fwtool.write_scenario(scenario, robot, params, result, law=law)
    host, out = run_host(ur5_build / HOST[law][0], scenario, tmp_path / "host.csv")
    assert "ticks 3000 faults 0 casadi_real double" in out
    assert host["x"].shape == (3000, robot.nx)
    state = result.s[1:] if law == "ftc_tick" else result.xc[1:]
    for name, ours, theirs in (("x", host["x"], result.x[1:]), ("tau", host["tau"], result.tau),
                               ("state", host["s"], state), ("diag", host["diag"], result.diag)):
        assert ours.shape == theirs.shape and np.max(np.abs(ours - theirs)) <= 1e-12, name
    # the fault moves the elbow (measured 3.7 mrad, 25 mrad in the first 0.1 s) and is estimated
    # (measured 44.9999, 45.026 N m)
    assert np.abs(result.error[2000:2100, 2]).max() > 1e-3
    assert abs(result.f_hat[-1, 2] - 45.0) <= 0.45


def test_ur5_sanitizers_report_nothing(ur5_build):
    proc = subprocess.run([str(ur5_build / "san" / "ftc_fuzz"), "10000", "12345"], capture_output=True,
                          text=True, timeout=120)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "fuzz: ok" in proc.stdout and "runtime error" not in text, text
    for fn in ("controller_step", "plant_step", "ftc_tick"):
        assert re.search(rf"^fuzz: {fn}: 10000 iterations .*, 0 failures", proc.stdout, re.M), (fn, proc.stdout)


@pytest.mark.parametrize("law", UR5_LAWS)
def test_ur5_qemu_runs_the_firmware_and_it_tracks_like_the_double_simulation(ur5_arm, law):
    assert "no double libm symbol" in (ur5_arm / ARM_DIR[law] / "nm-check.txt").read_text()
    status, log = qemu(ur5_arm, law)
    assert status == 0 and "ftc: ok" in log, log
    values = {k: int(v) for k, v in re.findall(r"^(\w+)=(-?\d+)$", log, re.M)}
    assert values["ticks"] == 3000 and values["overruns"] == 0 and values["servo_faults"] == 0
    assert values["nonfinite"] == 0
    _, _, result = ur5_run(law)
    n = result.n
    rms_d = np.sqrt(np.mean(result.error[1:] ** 2, axis=0))
    rms_arm = np.array([values[f"rms_nrad_j{j}"] for j in range(n)]) * 1e-9
    # plus a floor of 4 float spacings at the joint's position: the controller step holds
    # wrist 2 at -1.57 rad within 0.55 urad RMS, where a float step is 0.12 urad (measured
    # 0.70 urad in qemu; every other joint within 0.4 % of double, the tick's within 0.3 %)
    floor = 4 * np.spacing(np.abs(result.ref[:, :n]).max(axis=0).astype(np.float32)).astype(float)
    assert np.all(np.abs(rms_arm - rms_d) <= FLOAT_TRACKING[law][0] * rms_d + floor), (rms_arm, rms_d)


@pytest.mark.parametrize("law", UR5_LAWS)
def test_ur5_report_and_figures(ur5_arm, law, tmp_path):
    """The UR5's report and FIGURES-ur5.md content: the ELF fits the linker script's part; the
    figures over the ED-7220C's budgets are named, not hidden (the budgets are not the UR5's)."""
    folder = ur5_arm / ARM_DIR[law]
    if not (folder / "qemu.log").exists():
        qemu(ur5_arm, law)
    fn = f"{UR5}_{law}"
    out = tmp_path / "report.json"
    proc = subprocess.run([sys.executable, str(FW / "tools" / "fwtool.py"), "report", "--robot", UR5, "--elf",
                           str(folder / "ftc_fw.elf"), "--su", str(folder), "--su", str(ur5_arm / "arm" / "lib"),
                           "--tick", fn, "--tick", "ftc_app_tick", "--qemu-log", str(folder / "qemu.log"),
                           "--json", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    f = report["functions"][fn]
    assert report["data"] + report["bss"] <= 128 * 1024 and report["text"] <= 1024 * 1024
    assert f["call_graph_static_instructions"] > 1000 and report["law_instructions_mean"] > 1000
    assert f["static_instructions"] > 1000 and f["stack_bytes"] > 0, f["body"]     # the body, past a tail call
    assert 0 < f["worst_stack_static"] and 0 < report["qemu"]["stack_used"] <= report["qemu"]["stack_size"]
    figures = tmp_path / "FIGURES-ur5.md"
    fwtool.figures([out], figures, 168.0, 2.0, robot=UR5)
    text = figures.read_text()
    assert text.startswith("# Firmware figures: ur5\n") and "`scenarios/ur5/actuator_fault.toml`" in text
    over_text = f["call_graph_bytes"] > fwtool.TEXT_BUDGET_KIB * 1024
    assert (f"`{fn}` text {f['call_graph_bytes'] / 1024:.1f} KiB > {fwtool.TEXT_BUDGET_KIB} KiB" in text) == over_text
    slow = report["law_instructions_mean"] * 2.0 / 168.0 > 50
    assert (f"`{fn}` estimated" in text) == slow
