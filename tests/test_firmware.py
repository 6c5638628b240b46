"""The servo firmware of examples/firmware, built by mk/firmware.mk into a temporary folder.

- Host build (software in the loop): the firmware loop against the generated plant step
  equals ftc_core.simulate of the same scenario to 1e-12 (double, no noise, no quantisation).
- Float build (casadi_real = float): pure float maths (nm, -Wdouble-promotion -Werror), one
  controller step close to double, and a 10 s closed loop (float firmware, double plant)
  tracking like double (FLOAT_TRACKING: the bounds and the measured figures).
- Sanitizers: ASan + UBSan builds fed random and extreme inputs report nothing; controller
  outputs are finite for finite inputs.
- Cortex-M4F: the ELF links, its objects have no double maths, size and stack are within
  budget, and it runs on qemu's mps2-an386 tracking like the double simulation.
  Skipped, with the reason, only when the cross toolchain or qemu cannot be installed.
- Another robot, the imported UR5: tests/test_firmware_ur5.py.
"""
from __future__ import annotations

import ctypes
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from codegen import c_math
from firmware_build import ARM_DIR, FLOAT_TRACKING, FW, GEN, HOST, fwtool, make, need_cross_toolchain, qemu, run_host

# the control law the firmware calls: controller_step (default) or ftc_tick
LAWS = ["controller_step", "ftc_tick"]
@pytest.fixture(scope="module")
def build(tmp_path_factory):
    """Host, float and sanitizer builds (one make -j2)."""
    out = tmp_path_factory.mktemp("firmware")
    make(out, "firmware-host", f"{out}/san/ftc_fuzz", f"{out}/sanf/ftc_fuzz_float")
    return out


@pytest.fixture(scope="module")
def arm(build):
    """The Cortex-M4F ELFs; skips when the cross toolchain is missing and cannot be installed."""
    need_cross_toolchain(build)
    make(build, "firmware-arm")
    make(build, "firmware-arm", "FW_LAW_KIND=ftc_tick")
    return build


_runs = {}


def default_run(law: str, duration: float = 3.0):
    """ftc_core.simulate (simulate_ftc) of the default scenario (elbow fault at 2 s), cached."""
    if (law, duration) not in _runs:
        _runs[law, duration] = fwtool.simulate(duration, law=law)
    return _runs[law, duration]


# ---- host software in the loop ---------------------------------------------------------------
@pytest.mark.parametrize("law", LAWS)
def test_host_build_equals_python_simulation(build, law, tmp_path):
    robot, params, result = default_run(law)
    assert result.t[-1] == pytest.approx(3.0) and result.fault_torque[2000:, 2].min() == 5.0
    scenario = tmp_path / "scenario.txt"
    fwtool.write_scenario(scenario, robot, params, result, law=law)   # parameters, reference, faults
    host, out = run_host(build / HOST[law][0], scenario, tmp_path / "host.csv")
    assert "ticks 3000 faults 0 casadi_real double" in out
    assert host["x"].shape == (3000, robot.nx)
    np.testing.assert_allclose(host["t"], result.t[1:], rtol=0, atol=1e-12)
    state = result.s[1:] if law == "ftc_tick" else result.xc[1:]
    for name, ours, theirs in (("x", host["x"], result.x[1:]), ("tau", host["tau"], result.tau),
                               ("state", host["s"], state), ("diag", host["diag"], result.diag)):
        assert ours.shape == theirs.shape and np.max(np.abs(ours - theirs)) <= 1e-12, name
    # the scenario is not trivial: the fault moves the elbow and the adaptation answers it
    assert np.abs(result.error[2000:2100, 2]).max() > 1e-3
    assert abs(result.f_hat[-1, 2] - 5.0) <= 0.05    # the +5 N m fault is estimated (measured 4.9996, 5.0046)


def _host_with_encoder_fault(build, tmp_path, add):
    """The host tick build on the fault-free default scenario with `add` (steps, 2n) added to
    the readings: (CSV blocks, status line, exit code)."""
    robot, params, result = fwtool.simulate(3.0, fault=False, law="ftc_tick")
    scenario = tmp_path / "scenario.txt"
    fwtool.write_scenario(scenario, robot, params, result, law="ftc_tick", encoder_add=add(robot, result))
    csv = tmp_path / "host.csv"
    proc = subprocess.run([str(build / HOST["ftc_tick"][0]), str(scenario), str(csv)], capture_output=True,
                          text=True, timeout=120)
    return robot, result, fwtool.read_csv(csv), proc.stdout, proc.returncode


def test_firmware_takes_torque_off_when_both_encoders_of_a_joint_fail(build, tmp_path):
    """Both elbow encoders NaN from 1 s: the tick latches both after its 5-tick persistence and
    the application takes safe torque off on every joint, to the end (FTC_APP_ERR_SENSORS)."""
    def add(robot, result):
        out = np.zeros((result.tau.shape[0], 2 * robot.n))
        out[1000:, [2, robot.n + 2]] = np.nan
        return out
    robot, result, host, out, code = _host_with_encoder_fault(build, tmp_path, add)
    assert code == 1
    off = np.flatnonzero(np.all(host["tau"] == 0, axis=1))
    assert off.size and 1000 <= off[0] <= 1006 and np.array_equal(off, np.arange(off[0], 3000))
    assert "faults %d " % (3000 - off[0]) in out
    np.testing.assert_allclose(host["tau"][:1000], result.tau[:1000], rtol=0, atol=1e-12)


def test_firmware_stops_on_a_lasting_unisolated_disagreement_then_takes_torque_off(build, tmp_path):
    """The elbow's backup drifts at 0.1 rad/s from 1 s: no evidence names it, so the tick reports
    it unisolated (about 20 ms later, at 1.7 mrad) and keeps the primary; 100 ticks later the
    application freezes the set-point (the arm comes to rest while the reference moves on), and
    once |D| passes 0.1 rad (about 2 s) it takes torque off."""
    def add(robot, result):
        out = np.zeros((result.tau.shape[0], 2 * robot.n))
        out[1000:, robot.n + 2] = 0.1 * (result.t[1000:-1] - 1.0)
        return out
    robot, result, host, out, code = _host_with_encoder_fault(build, tmp_path, add)
    n = robot.n
    unisolated = host["diag"][:, robot.manifest["controller"]["tick"]["diag"].index("unisolated") * n + 2] > 0.5
    first = int(np.argmax(unisolated))
    assert unisolated.any() and 1005 <= first <= 1030                       # 1.7 mrad at 0.1 rad/s: 17 ms
    assert code == 1
    off = int(np.flatnonzero(np.all(host["tau"] == 0, axis=1))[0])
    assert 1950 <= off <= 2050
    held = slice(first + 300, off)                                       # set-point frozen: at rest
    assert np.abs(host["x"][held, n:2 * n]).max() <= 0.01
    assert np.abs(result.x[first + 300:off, n:2 * n]).max() >= 0.1      # while the reference moves


# ---- float build -----------------------------------------------------------------------------
def test_prelude_maps_maths_and_literals_by_casadi_real():
    code = "a=-4.0899999999999999e-03;\nb=(2.*a);\nc=casadi_fabs(sin(b));\n/* 3.5 sin( */ d=fmax(1e-05,.5);\n"
    out = c_math.portable(code)
    assert out == ("a=-FTC_R(0.00409);\nb=(FTC_R(2.)*a);\nc=casadi_fabs(FTC_SIN(b));\n"
                   "/* 3.5 sin( */ d=FTC_FMAX(FTC_R(1e-05),FTC_R(.5));\n")
    prelude = c_math.prelude("r")
    assert re.findall(r"#\s*include\s*\S+", prelude) == ["#include <math.h>"]
    expected = {"double": "a=-0.00409;b=(2.*a);c=casadi_fabs(sin(b));d=fmax(1e-05,.5);",
                "float": "a=-0.00409f;b=(2.f*a);c=casadi_fabs(sinf(b));d=fmaxf(1e-05f,.5f);"}
    for real, text in expected.items():
        flags = [] if real == "double" else ["-Dcasadi_real=float"]
        pre = subprocess.run(["cc", "-E", "-P", *flags, "-x", "c", "-"], input=prelude + out,
                             capture_output=True, text=True, check=True).stdout
        assert re.sub(r"\s+", "", pre[pre.index("a=-"):]) == text, pre[pre.index("a=-"):]


def test_literals_are_shortened_only_where_both_builds_read_the_same_constant(tmp_path):
    """c_math.shortest: the shortest decimal of CasADi's double is used where the C compiler
    reads it as the same double and the same float.  Next to a float's midpoint the two decimals
    can round to different floats: 8.134570598602295 (the shortest of the midpoint between the
    floats 8.13457 and 8.134571) reads as the upper float, CasADi's 17 digits as the lower one,
    so that literal is kept."""
    kept, shortened = "8.1345705986022949e+00", "4.0899999999999999e-03"
    assert c_math.shortest(kept) == kept and c_math.shortest(shortened) == "0.00409"
    assert c_math.shortest("2.") == "2." and c_math.shortest(".5") == ".5"
    source = tmp_path / "lit.c"
    source.write_text("#include <stdio.h>\nint main(void) {\n" + "".join(
        f'  printf("%a %a\\n", (double){text}, (double){text}f);\n'
        for text in (kept, repr(float(kept)), shortened, "0.00409")) + "  return 0;\n}\n")
    subprocess.run(["cc", "-std=c99", "-o", str(tmp_path / "lit"), str(source)], check=True)
    values = subprocess.run([str(tmp_path / "lit")], capture_output=True, text=True, check=True).stdout.split("\n")
    assert values[0].split()[0] == values[1].split()[0] and values[0].split()[1] != values[1].split()[1]
    assert values[2] == values[3]


def test_float_library_calls_only_float_maths(build):
    obj = build / "hostf" / "lib" / "ed7220c.o"      # compiled -Wdouble-promotion -Werror -pedantic
    undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True,
                               check=True).stdout.split()
    maths = {u for u in undefined if u != "U"}
    assert maths and all(m.endswith("f") for m in maths), maths     # sinf, cosf, expf, sqrtf, ...
    double_obj = build / "host" / "lib" / "ed7220c.o"
    double_maths = set(subprocess.run(["nm", "-u", str(double_obj)], capture_output=True, text=True,
                                      check=True).stdout.split()) - {"U"}
    # double maths there (gcc merges a sin and cos of one angle into sincos)
    assert "exp" in double_maths and ({"sin", "cos"} <= double_maths or "sincos" in double_maths), double_maths


def _float_step(build: Path, tmp_path: Path, robot):
    lib_path = tmp_path / "libed7220c_float.so"
    subprocess.run(["cc", "-shared", "-o", str(lib_path), str(build / "hostf" / "lib" / "ed7220c.o"), "-lm"],
                   check=True)
    lib = ctypes.CDLL(str(lib_path))
    entry = robot.manifest["functions"]["ed7220c_controller_step"]
    fn = lib.ed7220c_controller_step
    work = entry["work"]
    w = np.zeros(work["w"] + 1, dtype=np.float32)
    iw = np.zeros(work["iw"] + 1, dtype=np.int32)

    def step(*inputs):
        ins = [np.ascontiguousarray(a, dtype=np.float32) for a in inputs]
        outs = [np.full(int(np.prod(o["shape"])), np.nan, dtype=np.float32) for o in entry["outputs"]]
        arg = (ctypes.c_void_p * work["arg"])(*[a.ctypes.data for a in ins])
        res = (ctypes.c_void_p * work["res"])(*[a.ctypes.data for a in outs])
        assert fn(arg, res, iw.ctypes.data, w.ctypes.data, 0) == 0
        return [o.astype(float) for o in outs]
    return step


def test_float_controller_step_is_close_to_double(build, tmp_path):
    robot, params, _ = default_run("controller_step")
    step = _float_step(build, tmp_path, robot)
    p = params.vector(robot.manifest["controller"]["params"])
    rng = np.random.default_rng(7)
    n, lim, k = robot.n, robot.limits, 400
    q = rng.uniform(lim.q_min, lim.q_max, (k, n))
    qd = rng.uniform(-1, 1, (k, n)) * lim.qd_max
    ref = np.hstack([q - rng.normal(0, 1e-3, (k, n)), qd - rng.normal(0, 1e-2, (k, n)),
                     rng.uniform(-5, 5, (k, n))])
    xc = np.hstack([rng.uniform(-1e-3, 1e-3, (k, n)), rng.uniform(-0.5, 0.5, (k, n)) * params.f_max,
                    np.zeros((k, n))])
    tau_d, xc_d, _ = robot.functions["controller_step"](q, qd, ref, xc, np.tile(p, (k, 1)), np.full((k, 1), 1e-3))
    dtau, dxc = np.zeros((k, n)), np.zeros((k, 3 * n))
    for i in range(k):
        tau_f, xc_f, _ = step(q[i], qd[i], ref[i], xc[i], p, [1e-3])
        dtau[i], dxc[i] = np.abs(tau_f - tau_d[i]), np.abs(xc_f - xc_d[i])
    # measured: |d tau| <= 2e-5 tau_max (mostly q rounded to float, times the ~2000 N m/rad gain)
    assert np.all(dtau <= 1e-4 * lim.tau_max), dtau.max(axis=0)
    assert np.all(dxc[:, :n] <= 1e-8)                            # z_hat, rad (scale 1e-3)
    assert np.all(dxc[:, n:2 * n] <= 1e-5 * params.f_max)        # f_hat, N m
    assert np.all(dxc[:, 2 * n:] <= 1e-6)                        # rho_hat


@pytest.mark.parametrize("law", LAWS)
def test_float_closed_loop_tracks_like_double_for_10_s(build, law, tmp_path):
    """Float firmware (casadi_real = float) against the double plant, 10 s, fault at 2 s."""
    robot, params, result = default_run(law, 10.0)
    scenario = tmp_path / "scenario10.txt"
    fwtool.write_scenario(scenario, robot, params, result, law=law)
    host, out = run_host(build / HOST[law][1], scenario, tmp_path / "float.csv")
    assert "ticks 10000 faults 0 casadi_real float" in out
    error_f = host["x"][:, :robot.n] - result.ref[1:, :robot.n]
    error_d = result.x[1:, :robot.n] - result.ref[1:, :robot.n]
    rms_f, rms_d = np.sqrt(np.mean(error_f**2, axis=0)), np.sqrt(np.mean(error_d**2, axis=0))
    rms_tol, max_tol = FLOAT_TRACKING[law]
    assert np.all(np.abs(rms_f - rms_d) <= rms_tol * rms_d), (rms_f, rms_d)
    assert np.all(np.abs(error_f).max(axis=0) <= (1 + max_tol) * np.abs(error_d).max(axis=0))
    assert np.all(np.abs(host["tau"]) <= robot.limits.tau_max * (1 + 1e-6))


def test_cmake_snippet_adds_the_library_in_one_line(tmp_path, robot):
    if shutil.which("cmake") is None:
        pytest.skip("cmake not installed")
    (tmp_path / "main.c").write_text(r"""
#include <stdio.h>
#include "ed7220c.h"
int main(void) {
  static casadi_real w[ED7220C_SZ_W_MAX + 1];
  const casadi_real q[5] = {0.1f, -0.5f, 0.7f, 0.2f, -0.3f}, qd[5] = {0}, tau[5] = {1, 2, 3, 0.5f, 0.1f};
  const casadi_real z[5] = {0}, on = 1;
  casadi_real qdd[5];
  const casadi_real* arg[ED7220C_SZ_ARG_MAX] = {q, qd, tau, z, &on};
  casadi_real* res[ED7220C_SZ_RES_MAX] = {qdd};
  if (ed7220c_forward_dynamics(arg, res, 0, w, 0)) return 1;
  printf("%d %.9g\n", (int)sizeof(casadi_real), (double)qdd[2]);
  return 0;
}
""")
    (tmp_path / "CMakeLists.txt").write_text(f"""
cmake_minimum_required(VERSION 3.13)
project(ftc_cmake_check C)
include({FW / 'ftc.cmake'})
ftc_add_robot(ed7220c {GEN} FLOAT)
add_executable(app main.c)
target_link_libraries(app PRIVATE ed7220c)
""")
    for args in (["cmake", "-S", str(tmp_path), "-B", str(tmp_path / "b"), "-DCMAKE_BUILD_TYPE=Release"],
                 ["cmake", "--build", str(tmp_path / "b")]):
        proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout + proc.stderr
    size, qdd = subprocess.run([str(tmp_path / "b" / "app")], capture_output=True, text=True,
                               check=True).stdout.split()
    expected = robot.forward_dynamics([0.1, -0.5, 0.7, 0.2, -0.3], np.zeros(5), [1, 2, 3, 0.5, 0.1], np.zeros(5))[2]
    assert size == "4" and float(qdd) == pytest.approx(expected, rel=1e-4)


# ---- sanitizers ------------------------------------------------------------------------------
@pytest.mark.parametrize("exe", ["san/ftc_fuzz", "sanf/ftc_fuzz_float"])
def test_sanitizers_report_nothing_on_random_and_extreme_inputs(build, exe):
    path = build / exe
    symbols = subprocess.run(["nm", str(path)], capture_output=True, text=True, check=True).stdout
    assert "__asan_init" in symbols and "__ubsan_handle" in symbols      # really instrumented
    proc = subprocess.run([str(path), "30000", "12345"], capture_output=True, text=True, timeout=120)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text
    assert "fuzz: ok" in proc.stdout and "runtime error" not in text and "Sanitizer" not in text
    lines = [line for line in proc.stdout.splitlines() if line.startswith("fuzz: ")]
    for fn in ["controller_step", "plant_step", "ftc_tick"]:
        assert any(line.startswith(f"fuzz: {fn}: 30000 iterations") and ", 0 failures" in line
                   for line in lines), (fn, lines)


# ---- Cortex-M4F --------------------------------------------------------------------------------
DOUBLE_SYMBOL = re.compile(r"^(%s|sincos|__aeabi_d\w*|__aeabi_f2d|__aeabi_u?[il]2d)$" % "|".join(c_math.MATH_FUNCTIONS))


@pytest.mark.parametrize("law", LAWS)
def test_arm_build_has_no_double_maths(arm, law):
    objects = sorted((arm / ARM_DIR[law]).rglob("*.o")) + sorted((arm / "arm" / "lib").glob("*.o"))
    objects.append(arm / ARM_DIR[law] / "ftc_fw.elf")
    assert len(objects) >= 7
    for obj in objects:
        names = subprocess.run(["arm-none-eabi-nm", str(obj)], capture_output=True, text=True,
                               check=True).stdout.split()
        assert not [s for s in names if DOUBLE_SYMBOL.match(s)], obj
    lib = subprocess.run(["arm-none-eabi-nm", "-u", str(arm / "arm" / "lib" / "ed7220c.o")],
                         capture_output=True, text=True, check=True).stdout.split()
    assert {"sinf", "cosf", "expf"} <= set(lib)
    head = subprocess.run(["arm-none-eabi-readelf", "-h", "-A", str(objects[-1])],
                          capture_output=True, text=True, check=True).stdout
    for tag in ("Machine:                           ARM", "Tag_CPU_arch: v7E-M", "Tag_CPU_arch_profile: Microcontroller",
                "Tag_ABI_HardFP_use: SP only", "Tag_ABI_VFP_args: VFP registers"):
        assert tag in head, tag


@pytest.mark.parametrize("law", LAWS)
def test_qemu_runs_the_firmware_and_it_tracks_like_the_double_simulation(arm, law):
    status, log = qemu(arm, law)
    assert status == 0 and "ftc: ok" in log, log
    values = {k: int(v) for k, v in re.findall(r"^(\w+)=(-?\d+)$", log, re.M)}
    assert values["ticks"] == 3000 and values["overruns"] == 0 and values["servo_faults"] == 0
    assert values["nonfinite"] == 0
    _, _, result = default_run(law)
    rms_d = np.sqrt(np.mean(result.error[1:] ** 2, axis=0))
    rms_arm = np.array([values[f"rms_nrad_j{j}"] for j in range(result.n)]) * 1e-9
    assert np.all(np.abs(rms_arm - rms_d) <= FLOAT_TRACKING[law][0] * rms_d), (rms_arm, rms_d)


@pytest.mark.parametrize("law", LAWS)
def test_arm_size_and_stack_within_budget(arm, law):
    """Budgets of the law call on the Cortex-M4F (fwtool's TEXT_BUDGET_KIB, STACK_BUDGET_BYTES,
    the ones FIGURES.md shows): text with callees, and the deepest static stack.  The time
    estimate is reported (make firmware-report), not tested."""
    folder = arm / ARM_DIR[law]
    if not (folder / "qemu.log").exists():
        qemu(arm, law)
    out = folder / "report.json"
    fn = f"ed7220c_{law}"
    proc = subprocess.run([sys.executable, str(FW / "tools" / "fwtool.py"), "report", "--elf",
                           str(folder / "ftc_fw.elf"), "--su", str(folder), "--su", str(arm / "arm" / "lib"),
                           "--tick", fn, "--tick", "ftc_app_tick", "--qemu-log",
                           str(folder / "qemu.log"), "--json", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(out.read_text())
    law = report["functions"][fn]
    assert 0 < law["call_graph_bytes"] <= fwtool.TEXT_BUDGET_KIB * 1024
    # the exported symbol may be a tail call into its body: the report follows it (body), and
    # the deepest static frame sum along its call graph is what it needs
    assert law["static_instructions"] > 1000 and law["stack_bytes"] > 0, law["body"]
    assert 0 < law["worst_stack_static"] <= fwtool.STACK_BUDGET_BYTES and law["stack_kind"] == "static"
    assert 0 < report["qemu"]["stack_used"] <= 4096
    assert law["call_graph_static_instructions"] > 1000 and report["law_instructions_mean"] > 1000
    assert report["data"] + report["bss"] <= 128 * 1024 and report["text"] <= 1024 * 1024
