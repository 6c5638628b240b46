"""The robot's CPython extension (ftc_core/extension.c) against a plain ctypes call of the same C,
and its argument checks against ftc_core.cfunction.check_input's rules and messages."""
import ctypes

import numpy as np
import pytest

from ftc_core.cfunction import check_input


def ctypes_call(robot, short: str, args) -> list[np.ndarray]:
    """<robot>_<short> called through ctypes with contiguous copies: the reference."""
    entry = robot.manifest["functions"][f"{robot.name}_{short}"]
    fn = robot.c_function(short)
    ins = [np.array(a, dtype=float).ravel() for a in args]
    outs = [np.full(int(np.prod(p["shape"])), np.nan) for p in entry["outputs"]]
    work = entry["work"]
    arg = (ctypes.c_void_p * max(work["arg"], len(ins)))(*[a.ctypes.data for a in ins])
    res = (ctypes.c_void_p * max(work["res"], len(outs)))(*[o.ctypes.data for o in outs])
    iw = np.zeros(work["iw"] + 1, dtype=np.int32)
    w = np.zeros(work["w"] + 1)
    assert fn(arg, res, ctypes.c_void_p(iw.ctypes.data), ctypes.c_void_p(w.ctypes.data), 0) == 0
    shapes = [tuple(p["shape"][:1]) if p["shape"][1] == 1 else tuple(p["shape"]) for p in entry["outputs"]]
    return [o.reshape(s) for o, s in zip(outs, shapes)]


def random_inputs(robot, short: str, rng, count: int | None = None) -> list[np.ndarray]:
    """Inputs of every manifest shape, values in [-1, 1] (dt-like scalars in (0, 2e-3])."""
    args = []
    for p in robot.manifest["functions"][f"{robot.name}_{short}"]["inputs"]:
        rows, cols = p["shape"]
        shape = (rows,) if cols == 1 else (rows, cols)
        lead = () if count is None else (count,)
        if (rows, cols) == (1, 1):
            args.append(rng.uniform(1e-4, 2e-3, lead) if count is not None else float(rng.uniform(1e-4, 2e-3)))
        else:
            args.append(rng.uniform(-1, 1, lead + shape))
    return args


def as_list(result) -> list:
    return list(result) if isinstance(result, tuple) else [result]


def function_names(robot) -> list[str]:
    return sorted(robot.functions)


def test_every_manifest_function_is_exposed(robot):
    assert sorted(f"{robot.name}_{s}" for s in robot.functions) == sorted(robot.manifest["functions"])
    f = robot.functions["mass_matrix"]
    assert f.name == "ed7220c_mass_matrix" and f.inputs == (("q", (5,)),)
    assert f.outputs == (("M", (5, 5)),) and "inertia" in f.doc.lower()


@pytest.mark.parametrize("seed", range(3))
def test_single_calls_equal_the_ctypes_call_of_the_same_c(robot, seed):
    rng = np.random.default_rng(seed)
    for short in function_names(robot):
        args = random_inputs(robot, short, rng)
        got = as_list(robot.functions[short](*args))
        want = ctypes_call(robot, short, args)
        assert len(got) == len(want), short
        for g, w in zip(got, want):
            assert g.shape == w.shape and g.dtype == np.float64, short
            np.testing.assert_array_equal(g, w, err_msg=short)


def test_batch_equals_single_points_and_shared_inputs_broadcast(robot):
    rng = np.random.default_rng(7)
    k = 300                       # above the length from which the loop runs without the GIL
    for short in function_names(robot):
        args = random_inputs(robot, short, rng, count=k)
        shared = [a[0] if i % 2 else a for i, a in enumerate(args)]   # every other input shared
        for inputs in (args, shared):
            got = as_list(robot.functions[short](*inputs))
            assert all(g.shape[0] == k for g in got), short
            for point in (0, 1, k - 1):
                one = [a[point] if np.ndim(a) == np.ndim(b) else a for a, b in zip(inputs, args)]
                for g, w in zip(got, ctypes_call(robot, short, one)):
                    np.testing.assert_array_equal(g[point], w, err_msg=short)
        np.testing.assert_array_equal(as_list(robot.functions[short].batch(*args))[0],
                                      as_list(robot.functions[short](*args))[0])


def test_inputs_of_any_layout_and_type_are_read_alike(robot):
    q = np.linspace(-1, 1, 5)
    want = robot.mass_matrix(q)
    for same in (list(q), tuple(q), q.astype(np.float32).astype(float), np.repeat(q, 2)[::2],
                 q.astype(">f8"), np.asfortranarray(q)):
        np.testing.assert_array_equal(robot.mass_matrix(same), want)
    x = np.zeros(15)
    base = robot.plant_step(x, np.ones(5), 1e-3, 1.0)
    for dt in (np.float64(1e-3), np.array(1e-3), np.array([1e-3])):
        np.testing.assert_array_equal(robot.plant_step(x, np.ones(5), dt, True), base)
    np.testing.assert_array_equal(robot.plant_step(x, np.ones(5), 1e-3, False),
                                  robot.plant_step(x, np.ones(5), 1e-3, 0.0))


def test_out_is_filled_in_place_and_checked(robot):
    q = np.linspace(-1, 1, 5)
    out = np.empty((5, 5))
    assert robot.functions["mass_matrix"](q, out=out) is out
    np.testing.assert_array_equal(out, robot.mass_matrix(q))
    qs = np.tile(q, (4, 1))
    outs = (np.empty((4, 5)), np.empty((4, 5)))
    zdot, force = robot.functions["friction"](qs, 0.01 * qs, out=outs)
    assert zdot is outs[0] and force is outs[1]
    np.testing.assert_array_equal(force[2], robot.friction(q, 0.01 * q)[1])
    with pytest.raises(ValueError, match=r"argument 'out': expected a writeable C-contiguous float64 "
                                         r"array of shape \(5, 5\)"):
        robot.functions["mass_matrix"](q, out=np.empty((5, 4)))
    with pytest.raises(ValueError, match=r"argument 'out\[1\]'"):
        robot.functions["friction"](q, q, out=(np.empty(5), np.empty(5, dtype=np.float32)))
    with pytest.raises(ValueError, match="argument 'out': shares memory with argument 'x'"):
        x = np.zeros(15)
        robot.functions["plant_step"](x, np.zeros(5), 1e-3, 1.0, out=x)
    with pytest.raises(TypeError, match="unexpected keyword argument 'outs'"):
        robot.functions["mass_matrix"](q, outs=out)


BAD_SINGLE = [
    ("mass_matrix", [np.zeros(4)]),
    ("mass_matrix", [[0, 0, np.nan, 0, 0]]),
    ("mass_matrix", ["five"]),
    ("mass_matrix", [[[1, 2], [3]]]),
    ("mass_matrix", [3.0]),
    ("forward_dynamics", [np.zeros(5), np.zeros(5), [0, 0, -np.inf, 0, 0], np.zeros(5), 1.0]),
    ("forward_dynamics", [np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5), np.inf]),
    ("forward_dynamics", [np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5), [1.0, 0.0]]),
    ("forward_dynamics", [np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5), "on"]),
    ("plant_step", [np.zeros(15), np.zeros(5), np.nan, 1.0]),
    ("plant_step", [np.zeros(14), np.zeros(5), 1e-3, 1.0]),
]


@pytest.mark.parametrize("short, args", BAD_SINGLE)
def test_single_call_errors_say_what_check_input_says(robot, short, args):
    f = robot.functions[short]
    with pytest.raises(ValueError) as got:
        f(*args)
    want = None
    for (name, shape), value, port in zip(f.inputs, args, robot.manifest["functions"][f.name]["inputs"]):
        try:
            check_input(name, value, shape, finite=not port.get("nonfinite_ok", False))
        except ValueError as exc:
            want = str(exc)
            break
    assert str(got.value) == want


BAD_BATCH = [
    ("mass_matrix", [np.full((3, 5), np.nan)], "argument 'q': non-finite value nan at index (0, 0)"),
    ("mass_matrix", [np.zeros((3, 4))], "argument 'q': expected shape ('k', 5), got (3, 4)"),
    ("mass_matrix", [np.zeros((5, 1))], "argument 'q': expected shape ('k', 5), got (5, 1)"),
    ("forward_dynamics", [np.zeros((3, 5)), np.zeros((2, 5)), np.zeros((3, 5)), np.zeros((3, 5)), 1.0],
     "argument 'qd': batch of 2, expected 3"),
    ("forward_dynamics", [np.zeros((3, 5)), np.zeros(4), np.zeros((3, 5)), np.zeros((3, 5)), 1.0],
     "argument 'qd': expected shape ('k', 5), got (4,)"),
    ("forward_dynamics", [np.zeros((3, 5)), np.zeros(5), [[0, 0, 0, 0, 0], [0, 0, 0, 0, np.inf], [0] * 5],
                          np.zeros((3, 5)), 1.0], "argument 'tau': non-finite value inf at index (1, 4)"),
    ("forward_dynamics", [np.zeros((3, 5)), np.zeros(5), np.zeros((3, 5)), np.zeros((3, 5)), [1, 1, np.nan]],
     "argument 'friction': non-finite value nan at index (2, 0)"),
    ("forward_dynamics", [np.zeros((3, 5)), np.full(5, -np.inf), np.zeros((3, 5)), np.zeros((3, 5)), 1.0],
     "argument 'qd': non-finite value -inf at index (0, 0)"),
]


@pytest.mark.parametrize("short, args, message", BAD_BATCH)
def test_batch_errors_say_what_check_input_says(robot, short, args, message):
    with pytest.raises(ValueError) as got:
        robot.functions[short](*args)
    assert str(got.value) == message


def test_non_finite_allowed_where_the_manifest_says(robot):
    rng = np.random.default_rng(1)
    args = random_inputs(robot, "ftc_tick", rng)
    args[0][3] = np.nan                           # an invalid encoder reading: allowed
    tau, s_next, diag = robot.functions["ftc_tick"](*args)
    assert np.all(np.isfinite(tau))
    args[1][0] = np.inf                           # a reference is not
    with pytest.raises(ValueError, match=r"argument 'ref': non-finite value inf at index \(0,\)"):
        robot.functions["ftc_tick"](*args)


def test_wrong_argument_count_is_a_type_error(robot):
    with pytest.raises(TypeError, match=r"ed7220c_friction takes 2 arguments \(qd, z\), got 1"):
        robot.functions["friction"](np.zeros(5))
