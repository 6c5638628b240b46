"""The recursive formulation (codegen/recursive.py) equals the expanded Lagrangian
(codegen/lagrange.py): symbolically, as trig polynomials modulo s^2 + c^2 = 1, for small
arms (a DH one and a URDF one with skew axes, rpy, merged and massless links); numerically
for the committed ED-7220C C."""
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from codegen.dynamics import trig_assignments
from codegen.lagrange import derive_lagrange
from codegen.program import Program
from codegen.recursive import RecursiveModel
from codegen.robot_description import load_robot
from codegen.trigpoly import TrigRing
from codegen.urdf_description import load_urdf
from conftest import PLANAR2_TOML, random_states

ROOT = Path(__file__).resolve().parents[1]
WRIST3_URDF = ROOT / "tests" / "robots" / "wrist3.urdf"


def _robots():
    return {"planar2": load_robot(PLANAR2_TOML), "wrist3": load_urdf(WRIST3_URDF, "tool")}


def _expand(prog: Program, expr: sp.Expr, keep: set) -> sp.Expr:
    """An output of `prog` over its inputs and the trig symbols (named values substituted)."""
    env = {}
    for sym, value in prog.assignments:
        if sym not in keep:
            env[sym] = value.xreplace(env)
    return sp.expand(expr.xreplace(env))


@pytest.mark.parametrize("name", ["planar2", "wrist3"])
def test_recursive_equals_lagrangian_symbolically(name):
    robot = _robots()[name]
    n = robot.n
    lag = derive_lagrange(robot)
    prog = Program("proof", "")
    q = prog.input("q", n, "rad", "")
    v = prog.input("v", n, "rad/s", "")
    y = prog.input("y", n, "rad/s", "")
    rec = RecursiveModel(robot)
    trig_assignments(prog, rec, q)
    keep = set(lag.trig.sin_symbols) | set(lag.trig.cos_symbols)

    plain = {x: sp.Symbol(x.name) for x in [*v, *y]}

    def poly(expr):
        return trig.reduce(trig.ring.from_expr(_expand(prog, sp.sympify(expr), keep).xreplace(plain)))

    acc = sp.Matrix(sp.symbols(f"a0:{n}"))
    trig = TrigRing(n, extra=tuple(str(x) for x in [*v, *y, *acc]))
    m_lag = lag.mass_expr(False)
    pairs = [(rec.mass_matrix(prog), m_lag),
             (rec.bias(prog, v), lag.coriolis_expr(v, False) * v + lag.gravity_expr(False)),
             (rec.coriolis_times(prog, v, y), lag.coriolis_expr(v, False) * y),
             (rec.gravity_jacobian_times(prog, y), lag.gravity_jacobian_expr(False) * y),
             (sp.Matrix([rec.potential_energy(prog)]), sp.Matrix([lag.potential_expr(False)]))]
    if name == "planar2":   # the law's one-pass M a + C y + G (numerically for the ED-7220C below;
        # expanding it with wrist3's long rationals takes minutes)
        pairs.append((rec.law_torque(prog, None, v, y, acc),
                      m_lag * acc + lag.coriolis_expr(v, False) * y + lag.gravity_expr(False)))
    for ours, theirs in pairs:
        for a, b in zip(ours, theirs):
            assert poly(a) == poly(b)
    assert any(poly(x) != 0 for x in pairs[2][0])      # Coriolis terms exist: not 0 == 0


def test_recursive_programs_equal_the_committed_c(robot):
    """Every function of the ED-7220C derived by the recursions, evaluated by CasADi, equals
    the committed (Lagrangian) C at random states."""
    from codegen.export import to_casadi
    from codegen.pipeline import build_programs

    _, programs = build_programs(load_robot(ROOT / "codegen" / "robots" / "ed7220c.toml"), formulation="recursive")
    funcs = {p.name: to_casadi(p, "r") for p in programs}
    q, qd, z = random_states(robot, 20, seed=11)
    rng = np.random.default_rng(2)
    for k in range(20):
        tau = rng.uniform(-1, 1, robot.n) * robot.limits.tau_max
        np.testing.assert_allclose(np.array(funcs["mass_matrix"](q[k])).reshape(robot.n, robot.n),
                                   robot.mass_matrix(q[k]), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(np.array(funcs["coriolis_matrix"](q[k], qd[k])).reshape(robot.n, robot.n),
                                   robot.coriolis_matrix(q[k], qd[k]), rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(np.array(funcs["gravity"](q[k])).ravel(), robot.gravity(q[k]),
                                   rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(np.array(funcs["energy"](q[k], qd[k], z[k])).ravel(),
                                   robot.energy(q[k], qd[k], z[k]), rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(np.array(funcs["forward_dynamics"](q[k], qd[k], tau, z[k], 1.0)).ravel(),
                                   robot.forward_dynamics(q[k], qd[k], tau, z[k]), rtol=1e-11, atol=1e-11)
        # the law, and the closed-loop error dynamics off the reference
        ref = np.concatenate([q[k], qd[k], rng.uniform(-1, 1, robot.n)])
        p = rng.uniform(0.2, 0.9, robot.manifest["controller"]["param_count"])
        xc = rng.uniform(-0.1, 0.1, 3 * robot.n)
        ours = funcs["controller_step"](q[k], qd[k], ref, xc, p, 1e-3)
        theirs = robot.functions["controller_step"](q[k], qd[k], ref, xc, p, 1e-3)
        for a, b in zip(ours, theirs):
            np.testing.assert_allclose(np.array(a).ravel(), np.ravel(b), rtol=1e-11, atol=1e-11)
        xi, fault = rng.uniform(-0.1, 0.1, 3 * robot.n), rng.uniform(-1, 1, robot.n)
        ours = np.array(funcs["error_dynamics"](xi, fault, ref, p)).ravel()
        theirs = np.ravel(robot.functions["error_dynamics"](xi, fault, ref, p))
        np.testing.assert_allclose(ours, theirs, rtol=1e-11, atol=1e-11 * max(1.0, np.abs(theirs).max()))


SHARED = ("bias", "law_torque", "mass_matrix")     # C(q, v) y is the law's at a = 0, g = 0


def test_shared_recursions_are_one_c_function_each(robot, tmp_path):
    """The recursive ED-7220C written to C (export.write_c): each shared recursion (M, C v + G,
    C y, the law's M a + C y + G) is defined once, in its own translation unit, and called by
    the others, which keep no copy of it; the firmware tick keeps its recursions inline.  The
    units compile warning-free with the firmware's flags, double and float, and the library
    equals the committed (Lagrangian) C."""
    import subprocess

    import ftc_core
    from codegen.export import write_c
    from codegen.pipeline import build_programs, metadata

    desc = load_robot(ROOT / "codegen" / "robots" / "ed7220c.toml")
    _, programs = build_programs(desc, formulation="recursive")
    folder = tmp_path / "ed7220c"
    manifest = write_c(folder, "ed7220c", programs, metadata(desc))
    units = {p.name: p.read_text() for p in folder.glob("ed7220c_*.c")}
    assert sorted(manifest["shared_functions"]) == [f"ed7220c_rb_{s}" for s in SHARED]
    for short in SHARED:
        name = f"ed7220c_rb_{short}"
        defined = [u for u, text in units.items() if f"int {name}(const casadi_real** arg, casadi_real** res, "
                   "casadi_int* iw, casadi_real* w, int mem){" in text]
        copies = [u for u, text in units.items() if f"/* {name}:(" in text]
        callers = [u for u, text in units.items() if f" {name}\n" in text and u != f"{name}.c"]
        assert defined == copies == [f"{name}.c"]
        assert callers, name
    assert "_rb_" not in units["ed7220c_ftc_tick.c"]
    for real in ("double", "float"):
        for unit in sorted(units):
            if unit != "ed7220c_sim.c":
                subprocess.run(["gcc", "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter",
                                "-Wdouble-promotion", f"-Dcasadi_real={real}", "-I", str(folder), "-c",
                                str(folder / unit), "-o", str(tmp_path / f"{unit}.{real}.o")], check=True)
    ours = ftc_core.load(folder)
    q, qd, z = random_states(robot, 10, seed=5)
    rng = np.random.default_rng(4)
    for k in range(10):
        tau = rng.uniform(-1, 1, robot.n) * robot.limits.tau_max
        np.testing.assert_allclose(ours.mass_matrix(q[k]), robot.mass_matrix(q[k]), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(ours.coriolis_matrix(q[k], qd[k]), robot.coriolis_matrix(q[k], qd[k]),
                                   rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(ours.forward_dynamics(q[k], qd[k], tau, z[k]),
                                   robot.forward_dynamics(q[k], qd[k], tau, z[k]), rtol=1e-11, atol=1e-11)
        x = np.concatenate([q[k], qd[k], z[k]])
        np.testing.assert_allclose(ours.plant_step(x, tau, 1e-3), robot.plant_step(x, tau, 1e-3),
                                   rtol=1e-11, atol=1e-11)
        ref = np.concatenate([q[k], qd[k], rng.uniform(-1, 1, robot.n)])
        p = rng.uniform(0.2, 0.9, robot.manifest["controller"]["param_count"])
        xc = rng.uniform(-0.1, 0.1, 3 * robot.n)
        for a, b in zip(ours.functions["controller_step"](q[k], qd[k], ref, xc, p, 1e-3),
                        robot.functions["controller_step"](q[k], qd[k], ref, xc, p, 1e-3)):
            np.testing.assert_allclose(np.ravel(a), np.ravel(b), rtol=1e-11, atol=1e-11)


ATOL = 1e-15


def test_ur5_law_and_tick_equal_the_committed_c():
    """The UR5's programs as derived now (recursions; the tick inline), evaluated by CasADi,
    equal the committed generated/ur5 C to rounding (1e-12 relative) at random states: the
    controller step, the firmware tick (observers, isolation and law at two disagreeing
    encoders), forward dynamics and the plant step.  Run before regenerating, this is the
    check that a change of the recursions moved the UR5's results by rounding only."""
    import ftc_core
    from codegen.export import to_casadi
    from codegen.pipeline import build_programs
    from ftc_core.design import gains_for_bandwidth, tick_params

    _, programs = build_programs(load_robot(ROOT / "codegen" / "robots" / "ur5.toml"))
    ours = {p.name: to_casadi(p, "r") for p in programs
            if p.name in ("controller_step", "ftc_tick", "forward_dynamics", "plant_step")}
    robot = ftc_core.load(ROOT / "generated" / "ur5")
    n, lim = robot.n, robot.limits
    layout = robot.manifest["controller"]["tick"]
    p_tick = tick_params(robot, gains_for_bandwidth(robot, 60.0, dt=1e-3)).vector(layout["params"])
    p_law = p_tick[:robot.manifest["controller"]["param_count"]]
    rng = np.random.default_rng(13)

    def same(a, b):
        a, b = (a, b) if isinstance(b, tuple) else ([a], [b])       # one output or several
        assert len(a) == len(b)
        for x, y in zip(a, b):
            x, y = np.array(x).ravel(), np.ravel(y)
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=ATOL)

    for _ in range(20):
        q = rng.uniform(lim.q_min, lim.q_max) * 0.8
        qd, z = rng.uniform(-1, 1, n), rng.uniform(-1e-4, 1e-4, n)
        tau = rng.uniform(-0.5, 0.5, n) * lim.tau_max
        ref = np.concatenate([q + rng.uniform(-0.05, 0.05, n), rng.uniform(-1, 1, n), rng.uniform(-2, 2, n)])
        xc = rng.uniform(-0.1, 0.1, 3 * n)
        same(ours["controller_step"](q, qd, ref, xc, p_law, 1e-3),
             robot.functions["controller_step"](q, qd, ref, xc, p_law, 1e-3))
        same(ours["forward_dynamics"](q, qd, tau, z, 1.0), robot.functions["forward_dynamics"](q, qd, tau, z, 1.0))
        x = np.concatenate([q, qd, z])
        same(ours["plant_step"](x, tau, 1e-3, 1.0), robot.functions["plant_step"](x, tau, 1e-3, 1.0))
        # the tick a few ticks on from its start, the backup encoder 1-3 mrad off the primary
        y = np.concatenate([q, q + rng.uniform(1e-3, 3e-3, n)])
        s = robot.ftc_tick_init(y, qd)
        for _ in range(3):
            y = y + 1e-3 * np.concatenate([qd, qd])
            got = robot.functions["ftc_tick"](y, ref, s, p_tick, 1e-3)
            same(ours["ftc_tick"](y, ref, s, p_tick, 1e-3), got)
            s = np.ravel(got[1])


def test_hoisted_io_keeps_null_inputs_zero_and_null_outputs_skipped(tmp_path):
    """export.hoist_io (every generated function's reads and writes) gives the function's
    values, a null input reading as zeros and a null output skipped as CasADi's own C does,
    with no per-entry null test left."""
    import ctypes
    import subprocess

    from codegen.export import casadi_c, hoist_io, to_casadi

    prog = Program("h", "")
    x, y = prog.input("x", 3, "1", ""), prog.input("y", 2, "1", "")
    prog.output("out", sp.Matrix([x[0] * y[1] + x[2] - y[0], sp.sin(x[1]) * y[0] + 2]), "1", "")
    prog.output("other", sp.Matrix([x[0] - y[1]]), "1", "")
    f = to_casadi(prog, "t")
    code, _ = casadi_c(f)
    hoisted = hoist_io(code)
    assert "arg[0]? arg[0][" in code and "if (res[1]!=0)" in code
    assert "? arg[0][" not in hoisted and "? arg[1][" not in hoisted and "if (res[" not in hoisted
    (tmp_path / "h.c").write_text("#include <math.h>\n" + hoisted)
    lib = tmp_path / "h.so"
    subprocess.run(["gcc", "-std=c99", "-pedantic", "-O2", "-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter",
                    "-shared", "-fPIC", str(tmp_path / "h.c"), "-o", str(lib), "-lm"], check=True)
    fn = getattr(ctypes.CDLL(str(lib)), f.name())
    xs, ys = np.array([0.3, -1.2, 2.5]), np.array([0.7, -0.4])
    for given_y in (ys, None):
        for with_other in (True, False):
            out, other, work = np.zeros(2), np.full(1, 7.0), np.zeros(max(1, f.sz_w()))
            arg = (ctypes.c_void_p * 2)(xs.ctypes.data, None if given_y is None else given_y.ctypes.data)
            res = (ctypes.c_void_p * 2)(out.ctypes.data, other.ctypes.data if with_other else None)
            iw = (ctypes.c_int * max(1, f.sz_iw()))()
            assert fn(arg, res, iw, work.ctypes.data_as(ctypes.c_void_p), 0) == 0
            expected = f(xs, ys if given_y is not None else np.zeros(2))
            np.testing.assert_array_equal(out, np.array(expected[0]).ravel())
            np.testing.assert_array_equal(other, np.array(expected[1]).ravel() if with_other else [7.0])
