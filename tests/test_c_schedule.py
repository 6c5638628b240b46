"""codegen/c_schedule.py: the reordered C computes CasADi's outputs bit for bit with fewer values
live at once, and a body that calls a shared function is left as CasADi wrote it."""
import ctypes
import re
import subprocess

import numpy as np
import pytest
import sympy as sp

from codegen.c_schedule import schedule
from codegen.export import casadi_c, hoist_io, link_calls, select_min_max, static_helpers, to_casadi
from codegen.program import Program
from ftc_core.design import gains_for_bandwidth, tick_params
from ftc_core.sensor_faults import SensorFault
from ftc_core.simulate import simulate_ftc
from ftc_core.trajectory import Sinusoid

GCC = ["gcc", "-std=c99", "-pedantic", "-O2", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter",
       "-shared", "-fPIC"]


def _casadi_order(function) -> str:
    """The function's C as the exporter has it before the schedule (export.write_c)."""
    code, _ = casadi_c(function)
    return hoist_io(select_min_max(static_helpers(code)))


def _compiled(tmp_path, name: str, code: str):
    source, lib = tmp_path / f"{name}.c", tmp_path / f"{name}.so"
    source.write_text("#include <math.h>\n" + code)
    subprocess.run(GCC + [str(source), "-o", str(lib), "-lm"], check=True)
    return ctypes.CDLL(str(lib))


def _call(lib, function, inputs: list[np.ndarray]) -> list[np.ndarray]:
    outputs = [np.full(function.size1_out(j), np.nan) for j in range(function.n_out())]
    arg = (ctypes.c_void_p * len(inputs))(*[x.ctypes.data for x in inputs])
    res = (ctypes.c_void_p * len(outputs))(*[y.ctypes.data for y in outputs])
    iw = (ctypes.c_int * max(1, function.sz_iw()))()
    w = np.zeros(max(1, function.sz_w()))
    assert getattr(lib, function.name())(arg, res, iw, w.ctypes.data_as(ctypes.c_void_p), 0) == 0
    return outputs


def _declared(code: str) -> int:
    """How many a<i> variables the function's body declares: its live set's peak."""
    return sum(len(re.findall(r"\ba\d+\b", line)) for line in code.splitlines() if line.startswith("  casadi_real a"))


def _tick_program(reference):
    return next(p for p in reference.programs if p.name == "ftc_tick")


def test_the_scheduled_tick_gives_casadis_outputs_bit_for_bit_with_fewer_values_live(robot, reference, tmp_path):
    """The ED-7220C's tick, CasADi's order against the schedule's, on 200 ticks of a closed loop
    with an offset encoder (detection, isolation and switching all act): every output's bits
    equal.  The body declares 277 variables where CasADi's declares 418 (the live set's peak;
    the x86 tick 6,503 -> 6,394 instructions, bench/panda.py)."""
    function = to_casadi(_tick_program(reference), robot.name)
    before = _casadi_order(function)
    after = schedule(before)
    assert after != before
    assert _declared(after) <= 0.7 * _declared(before)                  # measured 277 / 418 = 0.66
    libs = [_compiled(tmp_path, name, code) for name, code in (("casadi", before), ("scheduled", after))]
    params = tick_params(robot, gains_for_bandwidth(robot, 60.0, dt=1e-3))
    motion = [Sinusoid(0.2 * i, 0.3, 0.2 + 0.05 * i, ramp=0.5) for i in range(robot.n)]
    res = simulate_ftc(robot, motion, 2.0, params, sensor_faults=[SensorFault(1, "backup", "offset", 1.0, 0.05)],
                       q_quantum=np.radians(1 / 48), noise_std=1e-4, seed=1)
    assert res.diag_block("failb")[-1, 1] == 1                         # the offset is latched in the run
    p = params.vector(robot.manifest["controller"]["tick"]["params"])
    for k in range(0, res.y.shape[0], 10):
        inputs = [np.ascontiguousarray(v, dtype=float) for v in (res.y[k], res.ref[k], res.s[k], p, [1e-3])]
        ours, casadis = (_call(lib, function, inputs) for lib in reversed(libs))
        for a, b in zip(ours, casadis):
            assert np.array_equal(a.view(np.uint64), b.view(np.uint64)), k


def test_a_body_with_a_call_is_left_as_casadi_wrote_it():
    """A function calling a shared one sets up the callee's arguments in its work array: those
    are not statements on values, so the schedule does not move them or what lies between."""
    inner = Program("inner", "")
    u = inner.input("u", 2, "1", "")
    inner.output("v", sp.Matrix([u[0] * u[1], sp.sin(u[0])]), "1", "")
    outer = Program("outer", "")
    x = outer.input("x", 2, "1", "")
    (v,) = outer.call(inner, [sp.Matrix([x[0] + 1, x[1] * x[0]])], "w")
    outer.output("y", sp.Matrix([v[0] + x[1], v[1] * v[0]]), "1", "")
    callees = {}
    code = _casadi_order(to_casadi(outer, "t", callees))
    code = link_calls(code, {f.name() for _, f in callees.values()})
    assert "arg[" in code.split("static int casadi_f0")[1]
    assert schedule(code) == code


@pytest.mark.parametrize("seed", [0, 1])
def test_shared_values_and_reused_names_keep_their_values(tmp_path, seed):
    """A small body where one value feeds outputs far apart and names are reused at once (a
    statement taking its operand's name): random inputs give CasADi's bits, NaN and all."""
    prog = Program("m", "")
    x = prog.input("x", 4, "1", "")
    shared = prog.let(sp.sin(x[0]) * x[1] - x[2], "s")
    prog.output("a", sp.Matrix([shared * x[3], sp.Max(shared, x[0]) + 2]), "1", "")
    prog.output("b", sp.Matrix([sp.Piecewise((x[1], x[2] > shared), (x[3], True)), sp.exp(-shared**2) * x[0]]),
                "1", "")
    function = to_casadi(prog, "t")
    before = _casadi_order(function)
    after = schedule(before)
    libs = [_compiled(tmp_path, name, code) for name, code in (("casadi", before), ("scheduled", after))]
    rng = np.random.default_rng(seed)
    for _ in range(50):
        xs = rng.normal(size=4) * 3
        xs[rng.integers(4)] = np.nan if rng.random() < 0.2 else xs[0]
        ours, casadis = (_call(lib, function, [xs]) for lib in reversed(libs))
        for a, b in zip(ours, casadis):
            assert np.array_equal(a.view(np.uint64), b.view(np.uint64))
