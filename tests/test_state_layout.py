"""The servo states' layouts and start values are declared once (codegen/control_laws.py STATE,
codegen/ftc_tick.py STATE; codegen/c_init.py reads them) and everything else is
written from that declaration: the manifest, the header's offset macros and <robot>_init.c,
which ftc_core.simulate and the example firmware call.  These tests fail when the start values
or the offsets are typed a second time, by hand, anywhere in the project."""
from __future__ import annotations

import ast
import ctypes
import json
import re

import numpy as np
import pytest

import ftc_core
from codegen import c_init, control_laws, ftc_tick
from conftest import ROOT
from ftc_core.design import gains_for_bandwidth, tick_params
from ftc_core.simulate import ftc_initial_state, simulate, simulate_ftc
from ftc_core.trajectory import Sinusoid

ROBOTS = ("ed7220c", "ur5")
SKIP_DIRS = {".venv", "generated", "build", ".git", "node_modules", "__pycache__", ".pytest_cache"}
STATE_NAMES = {name for name, _, _ in ftc_tick.STATE}


@pytest.fixture(scope="module", params=ROBOTS)
def arm(request):
    return ftc_core.load(request.param)


def declared(entries: list[dict], size: int, y, qd) -> np.ndarray:
    """The state the declaration describes, read from the manifest's layout (not typed here)."""
    n = len(qd) if qd is not None else len(y) // 2
    out = np.full(size, np.nan)
    first = lambda own, other: np.where(np.isfinite(own), own, np.where(np.isfinite(other), other, 0.0))
    y = np.asarray(y, dtype=float)
    sources = {"primary": lambda: first(y[:n], y[n:]), "backup": lambda: first(y[n:], y[:n]),
               "velocity": lambda: np.zeros(n) if qd is None else qd}
    for e in entries:
        init = e["initial"]
        out[e["offset"]:e["offset"] + e["size"]] = sources[init]() if isinstance(init, str) else init
    return out


# ---- the generated init is the declaration -----------------------------------------------
def test_generated_init_sets_every_entry_to_its_declared_start_value(arm):
    tick, ctrl = arm.manifest["controller"]["tick"], arm.manifest["controller"]
    assert set(arm.manifest["init"]["sources"]) == {"primary", "backup", "velocity"}
    assert {e["initial"] for e in tick["state"]} - {"primary", "backup", "velocity"} <= {0.0, -1.0}
    rng = np.random.default_rng(7)
    raw = arm.c_function("ftc_tick_init")
    raw.restype, raw.argtypes = None, [ctypes.c_void_p] * 3
    for k in range(50):
        y = rng.uniform(-3, 3, 2 * arm.n)
        qd = rng.uniform(-2, 2, arm.n) if k % 5 else None
        s = arm.ftc_tick_init(y, qd)
        want = declared(tick["state"], tick["state_size"], y, None if qd is None else qd)
        assert s.tobytes() == want.tobytes()
        # the raw C writes every entry (a NaN left behind would be an entry it forgot)
        buf = np.full(tick["state_size"], np.nan)
        raw(y.ctypes.data, None if qd is None else np.ascontiguousarray(qd).ctypes.data, buf.ctypes.data)
        assert buf.tobytes() == want.tobytes()
    xc = np.full(ctrl["state_size"], np.nan)
    raw_controller = arm.c_function("controller_init")
    raw_controller.restype, raw_controller.argtypes = None, [ctypes.c_void_p]
    raw_controller(xc.ctypes.data)
    assert xc.tobytes() == declared(ctrl["state_layout"], ctrl["state_size"], [], np.zeros(arm.n)).tobytes()
    assert np.array_equal(arm.controller_init(), xc)


def test_a_non_finite_first_reading_starts_its_observer_at_the_other_encoders(robot):
    """An observer must start finite (a NaN in its state would stay): a NaN or Inf first
    reading gives way to the other encoder's reading, and to 0 when neither is finite; the
    tick then judges the readings as at any tick."""
    tick = robot.manifest["controller"]["tick"]
    at = {e["name"]: e["offset"] for e in tick["state"]}
    n = robot.n
    y = np.linspace(0.1, 0.2, 2 * n)
    y[1], y[n + 2], y[3], y[n + 3] = np.nan, np.inf, -np.inf, np.nan
    s = robot.ftc_tick_init(y)
    assert np.isfinite(s).all()
    assert s[at["q1p"] + 1] == y[n + 1] and s[at["q1b"] + 2] == y[2]
    assert s[at["q1p"] + 3] == 0.0 and s[at["q1b"] + 3] == 0.0
    assert s[at["q1p"] + 0] == y[0] and s[at["q1b"] + 0] == y[n]
    with pytest.raises(ValueError, match="argument 'y': expected shape"):
        robot.ftc_tick_init(np.zeros(robot.n))
    with pytest.raises(ValueError, match="argument 'qd': non-finite"):
        robot.ftc_tick_init(y, np.full(robot.n, np.inf))


def test_a_model_without_init_functions_is_refused_in_one_line(tmp_path):
    folder = tmp_path / "ed7220c"
    folder.mkdir()
    manifest = json.loads((ROOT / "generated" / "ed7220c" / "manifest.json").read_text())
    del manifest["init"]
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"^\S*manifest\.json: no field 'init' .*regenerate it") as error:
        ftc_core.load(folder)
    assert "\n" not in str(error.value)


def test_simulations_start_from_the_generated_init(arm):
    """simulate_ftc's s[0] and simulate's xc[0] are the generated init's, which for the true
    angle and velocity is the start the runtime had typed before (both observers at the true
    state, the rest 0 (and the latch times, -1, before the tick dropped them): bit for bit, measured on both robots before the change)."""
    n = arm.n
    gains = gains_for_bandwidth(arm, 60.0, dt=1e-3)
    refs = [Sinusoid(0.05, 0.2, 0.5, ramp=0.1)] * n
    q0 = np.linspace(-0.3, 0.2, n)
    res = simulate_ftc(arm, refs, 0.02, tick_params(arm, gains), q0=q0)
    x0 = res.x[0]
    assert np.array_equal(res.s[0], arm.ftc_tick_init(np.concatenate([q0, q0]), x0[n:2 * n]))
    assert np.array_equal(res.s[0], ftc_initial_state(arm, x0))
    tick = arm.manifest["controller"]["tick"]
    want = declared(tick["state"], tick["state_size"], np.concatenate([x0[:n], x0[:n]]), x0[n:2 * n])
    assert res.s[0].tobytes() == want.tobytes()
    plain = simulate(arm, refs, 0.02, gains, q0=q0)
    assert np.array_equal(plain.xc[0], arm.controller_init())
    assert np.array_equal(res.xc[0], arm.controller_init())      # the tick's law part is the controller's


# ---- the declaration itself ----------------------------------------------------------------
def test_the_tick_state_holds_the_controller_state_as_declared_not_retyped():
    start = ftc_tick.STATE.index(control_laws.STATE[0])
    assert all(a is b for a, b in zip(ftc_tick.STATE[start:], control_laws.STATE))
    for name in ROBOTS:
        manifest = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
        ctrl = manifest["controller"]
        tick = {e["name"]: e for e in ctrl["tick"]["state"]}
        base = tick[ctrl["state_layout"][0]["name"]]["offset"]
        for e in ctrl["state_layout"]:
            assert {**tick[e["name"]], "offset": tick[e["name"]]["offset"] - base} == e


def test_declaration_errors_name_the_declaration_and_the_entry():
    with pytest.raises(ValueError, match=r"^here: state entry 'a' declared twice$"):
        c_init.layout("here", [("a", "rad", 0), ("a", "rad", 0)], 2)
    with pytest.raises(ValueError, match=r"^here: state entry 'b': initial 'reading' is not primary, backup, "):
        c_init.layout("here", [("b", "rad", "reading")], 2)
    with pytest.raises(ValueError, match=r"^here: state entry 'c': initial nan is not a finite number$"):
        c_init.layout("here", [("c", "rad", float("nan"))], 2)


def test_header_offsets_are_the_manifest_layouts():
    for name in ROBOTS:
        manifest = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
        header = (ROOT / "generated" / name / f"{name}.h").read_text()
        macros = dict(re.findall(rf"#define {name.upper()}_([SC]_\w+) (\d+)", header))
        want = {f"S_{e['name'].upper()}": str(e["offset"]) for e in manifest["controller"]["tick"]["state"]}
        want |= {f"C_{e['name'].upper()}": str(e["offset"]) for e in manifest["controller"]["state_layout"]}
        assert macros == want


# ---- nothing typed twice --------------------------------------------------------------------
def _sources(*suffixes):
    for path in sorted(ROOT.rglob("*")):
        if path.suffix in suffixes and not SKIP_DIRS & set(path.relative_to(ROOT).parts):
            yield path


def _is_state_name(node) -> bool:
    return isinstance(node, ast.Constant) and node.value in STATE_NAMES


def python_findings(text: str) -> list[int]:
    """Lines of Python that type tick start values: a write at an index looked up by a state
    entry's name (s[at["q1p"] + i] = ...), or a (state names, value) pair."""
    found = []
    for node in ast.walk(ast.parse(text)):
        targets = node.targets if isinstance(node, ast.Assign) else \
            [node.target] if isinstance(node, (ast.AugAssign, ast.AnnAssign)) else []
        for target in targets:
            for sub in ast.walk(target):
                if isinstance(sub, ast.Subscript) and any(
                        isinstance(inner, ast.Subscript) and _is_state_name(inner.slice) for inner in ast.walk(sub.slice)):
                    found.append(node.lineno)
        if isinstance(node, (ast.Tuple, ast.List)) and len(node.elts) == 2:
            first, value = node.elts
            names = first.elts if isinstance(first, (ast.Tuple, ast.List)) else [first]
            if names and all(_is_state_name(e) for e in names) and \
                    not (isinstance(value, ast.Constant) and isinstance(value.value, str)):
                found.append(node.lineno)
    return sorted(set(found))


_OFFSET_MACRO = r"(?:FTC_UC\(_[SC]_\w+\)|\b[A-Z][A-Z0-9]*_[SC]_[A-Z0-9_]+\b)"
_C_WRITE = re.compile(_OFFSET_MACRO + r"[^;\]\n]*\]\s*=(?!=)")
_C_CONSTANT = re.compile(r"[<>]=?\s*" + _OFFSET_MACRO + r"[^;\n]*\breturn\s*[-+(]*\s*(?:FTC_REAL\()?\d")


def c_findings(text: str) -> list[int]:
    """Lines of C that write a state entry at its offset macro, or return a constant for the
    entries of an offset range (i >= <R>_S_CNTP ... return 0)."""
    return [k + 1 for k, line in enumerate(text.splitlines()) if _C_WRITE.search(line) or _C_CONSTANT.search(line)]


OLD_PYTHON = '''
def ftc_initial_state(robot, x0):
    for names, value in ((("q1p", "q1b"), x0[:n]), (("q2p", "q2b"), x0[n:2 * n]), (("cntp", "cntb"), 0.0)):
        for name in names:
            s0[layout[name]["offset"]:layout[name]["offset"] + n] = value
s[at["q1p"] + SHOULDER] = s[at["q1b"] + SHOULDER] = -0.35
s[at["cntp"]:at["cntp"] + robot.n] = s[at["cntb"]:at["cntb"] + robot.n] = 0
'''
OLD_C = '''
    law_s[FTC_UC(_S_Q1P) + i] = first->y[i];
    law_s[FTC_UC(_S_Q2P) + i] = law_s[FTC_UC(_S_Q2B) + i] = first->qd[i];
    s[ED7220C_S_CNTP + i] = 0;
    if (i >= FTC_UC(_S_CNTP) && i < FTC_UC(_S_CNTB) + NQ) return 0;
'''
READS = '''
x = s[at["cntp"] + SHOULDER]
qp = res.state_block("q2p")
p[entry["offset"]:entry["offset"] + entry["size"]] = value
hold[j] = law_s_next[(backup ? FTC_UC(_S_Q1B) : FTC_UC(_S_Q1P)) + j];
if (law_s_next[FTC_UC(_S_FAILP) + i] > FTC_REAL(0.5)) return 1;
return k >= FTC_UC(_S_CNTP);
'''


def test_the_checks_catch_the_start_values_that_were_typed_by_hand():
    assert python_findings(OLD_PYTHON) == [3, 6, 7]
    assert c_findings(OLD_C) == [2, 3, 4, 5]
    python_reads, c_reads = READS.splitlines()[1:4], READS.splitlines()[4:]
    assert python_findings("\n".join(python_reads)) == [] and c_findings("\n".join(c_reads)) == []


def test_no_hand_written_file_types_tick_start_values_or_assigns_state_offsets():
    found = []
    for path in _sources(".py"):
        if path.parent == ROOT / "codegen" and path.name in {"ftc_tick.py", "control_laws.py", "c_init.py"}:
            continue      # the declarations and the generator that reads them
        found += [f"{path.relative_to(ROOT)}:{line}" for line in python_findings(path.read_text())]
    for path in _sources(".c", ".h"):
        found += [f"{path.relative_to(ROOT)}:{line}" for line in c_findings(path.read_text())]
    assert not found, "start values typed outside their declaration: " + ", ".join(found)


def test_each_state_entry_is_declared_once_in_codegen():
    """One (name, unit, initial) row per entry in codegen/, and no layout retyped as text
    ("[z_hat, f_hat, rho_hat]" is written from control_laws.STATE)."""
    rows, lists = {}, []
    names = STATE_NAMES
    for path in sorted((ROOT / "codegen").glob("*.py")):
        tree = ast.parse(path.read_text())
        docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                      if isinstance(n, (ast.Module, ast.FunctionDef, ast.ClassDef)) and n.body
                      and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
        for node in ast.walk(tree):
            if isinstance(node, ast.Tuple) and len(node.elts) == 3 and _is_state_name(node.elts[0]) \
                    and isinstance(node.elts[1], ast.Constant) and isinstance(node.elts[1].value, str):
                rows.setdefault(node.elts[0].value, []).append(f"{path.name}:{node.lineno}")
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
                for listed in re.findall(r"\[([\w, ]+)\]", node.value):
                    if sum(part.strip() in names for part in listed.split(",")) >= 2:
                        lists.append(f"{path.name}:{node.lineno}: {node.value!r}")
    assert set(rows) == names and all(len(where) == 1 for where in rows.values()), rows
    assert not lists, lists


# ---- the parameter layouts: declared in codegen, the runtime's classes built from the manifest --
from codegen import tick_state  # noqa: E402
from ftc_core import controller  # noqa: E402
from ftc_core.simulate import io_struct  # noqa: E402

PARAM_NAMES = {param.name for param in control_laws.JOINT_PARAMS + control_laws.FLAG_PARAMS
               + tick_state.TICK_JOINT_PARAMS + tick_state.TICK_FLAG_PARAMS}
# The runtime's parameter modules: no parameter name typed in them at all.
PARAMETER_MODULES = ("ftc_core/controller.py", "ftc_core/simulate.py")
# Elsewhere in ftc_core, lists of names that are a file format's keys (scenario, campaign, panel
# switches), not the layout: the ones found when the classes were made from the manifest, for their
# owners to read from the manifest; no other file may list two or more parameter names.
FORMAT_KEYS = {
    "ftc_core/campaign/execute.py": {"adapt_f", "adapt_rho", "sensor_ftc", "friction_comp"},
    "ftc_core/campaign/spec.py": {"adapt_f", "adapt_rho", "gamma_rho", "friction_comp", "sensor_ftc"},
    "ftc_core/panel/app.py": {"adapt_f", "sensor_ftc"},
    "ftc_core/panel/form.py": {"friction_comp", "adapt_f", "adapt_rho", "sensor_ftc"},
    "ftc_core/panel/layout.py": {"friction_comp", "adapt_f", "adapt_rho", "sensor_ftc"},
    "ftc_core/scenario/__init__.py": {"adapt_f", "adapt_rho", "friction_comp", "sensor_ftc"},
    "ftc_core/scenario/schema.py": {"adapt_f", "adapt_rho", "gamma_rho", "friction_comp", "sensor_ftc", "tau_max"},
    "ftc_core/scenario/variants.py": {"adapt_f", "sensor_ftc"},
}


def typed_names(text: str) -> list[tuple[int, str]]:
    """(line, name) of every parameter name typed in a parameter module: a string constant or a
    class field."""
    found = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in PARAM_NAMES:
            found.append((node.lineno, node.value))
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.target.id in PARAM_NAMES:
            found.append((node.lineno, node.target.id))
    return sorted(found)


def listed_names(text: str) -> list[tuple[int, frozenset]]:
    """(line, names) of every class with two or more fields, and every literal tuple, list, set or
    dict with two or more entries, named after parameters."""
    found = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.ClassDef):
            names = [s.target.id for s in node.body if isinstance(s, ast.AnnAssign)
                     and isinstance(s.target, ast.Name) and s.target.id in PARAM_NAMES]
        else:
            elts = node.elts if isinstance(node, (ast.Tuple, ast.List, ast.Set)) else \
                node.keys if isinstance(node, ast.Dict) else []
            names = [e.value for e in elts if isinstance(e, ast.Constant) and e.value in PARAM_NAMES]
        if len(names) >= 2:
            found.append((node.lineno, frozenset(names)))
    return found


OLD_CONTROLLER = '''
JOINT_FIELDS = ("k1", "k2", "inertia")
@dataclass(frozen=True)
class TickParams:
    controller: ControllerParams
    obs_l1: np.ndarray
    persistence: int = 5
    def check(self):
        if np.any(getattr(self, "rho_max") >= 1): raise ValueError("...")
'''


def test_the_checks_catch_parameter_names_typed_by_hand():
    assert typed_names(OLD_CONTROLLER) == [(2, "inertia"), (2, "k1"), (2, "k2"), (6, "obs_l1"),
                                           (7, "persistence"), (9, "rho_max")]
    assert sorted(line for line, _ in listed_names(OLD_CONTROLLER)) == [2, 4]
    assert typed_names("names = [e.name for e in entries]\n") == []


def test_no_parameter_name_declared_in_codegen_is_typed_again_in_ftc_core():
    typed = [f"{where}:{line}: {name!r}" for where in PARAMETER_MODULES
             for line, name in typed_names((ROOT / where).read_text())]
    assert not typed, "parameter names typed in the runtime's parameter modules: " + ", ".join(typed)
    listed = []
    for path in sorted((ROOT / "ftc_core").rglob("*.py")):
        where = str(path.relative_to(ROOT))
        listed += [f"{where}:{line}: {sorted(names)}" for line, names in listed_names(path.read_text())
                   if not names <= FORMAT_KEYS.get(where, set())]
    assert not listed, "parameter names listed again in ftc_core: " + ", ".join(listed)


def test_the_manifest_carries_each_parameters_declared_default_bounds_and_kind():
    """Every entry of the tick's layout (the controller's first) is its codegen declaration:
    per joint or per robot, default and bounds, so the runtime reads them rather than types them."""
    declared = {}
    for joint, flags in ((control_laws.JOINT_PARAMS, control_laws.FLAG_PARAMS),
                         (tick_state.TICK_JOINT_PARAMS, tick_state.TICK_FLAG_PARAMS)):
        declared |= {p.name: (p, "joint") for p in joint} | {p.name: (p, "robot") for p in flags}
    for name in ROBOTS:
        manifest = json.loads((ROOT / "generated" / name / "manifest.json").read_text())
        entries = manifest["controller"]["tick"]["params"]
        assert [e["name"] for e in entries] == list(declared)
        for e in entries:
            param, per = declared[e["name"]]
            assert (e["per"], e.get("default"), e.get("bounds")) == (per, param.default, param.bounds), e["name"]


@pytest.mark.parametrize("cls, key", [(controller.ControllerParams, "params"), (controller.TickParams, "tick")])
def test_the_parameter_classes_are_the_manifest_layouts(arm, cls, key):
    from dataclasses import MISSING, fields

    ctrl = arm.manifest["controller"]
    layout = ctrl["params"] if key == "params" else ctrl["tick"]["params"]
    own = layout if key == "params" else layout[len(ctrl["params"]):]
    got = [f for f in fields(cls) if f.name != "controller"]
    assert [f.name for f in got] == [e["name"] for e in own]
    for f, e in zip(got, own):
        assert (f.type is np.ndarray) == (e["size"] == arm.n) and (e["size"] in (1, arm.n))
        assert f"{e['name']} : " in cls.__doc__ and e["doc"] in cls.__doc__ and e["unit"] in cls.__doc__
        if f.type is not np.ndarray:                         # scalars: typed by unit, a default
            assert f.type is {"0/1": bool, "ticks": int}.get(e["unit"], float) and f.default is not MISSING
    params = tick_params(arm, gains_for_bandwidth(arm, 60.0, dt=1e-3))
    params = params.controller if key == "params" else params
    p = params.vector(layout)
    count = ctrl["param_count"] if key == "params" else ctrl["tick"]["param_count"]
    assert p.size == sum(e["size"] for e in layout) == count
    for e in layout:
        source = params if key == "params" or e in own else params.controller
        value = np.asarray(getattr(source, e["name"]), dtype=float).reshape(-1)
        assert p[e["offset"]:e["offset"] + e["size"]].tobytes() == value.tobytes()


def test_a_layout_the_classes_were_not_built_from_is_refused_in_one_line(robot):
    params = gains_for_bandwidth(robot, 60.0, dt=1e-3)
    layout = [dict(e) for e in robot.manifest["controller"]["params"]]
    layout[3]["name"] = "lambda"
    refused = r"^manifest controller\.params: extra \['lambda'\], missing \['lam'\] .*regenerate it$"
    with pytest.raises(ValueError, match=refused):
        params.vector(layout)
    with pytest.raises(ValueError, match=r"^controller parameter 'rho_max': must be < 1, got \[1\. "):
        params.with_(rho_max=1.0).vector(robot.manifest["controller"]["params"])
    tick = tick_params(robot, params)
    with pytest.raises(ValueError, match=r"^tick parameter 'persistence': must be >= 1, got 0$"):
        tick.with_(persistence=0).vector(robot.manifest["controller"]["tick"]["params"])
    with pytest.raises(ValueError, match=r"^tick parameter 'obs_l1': expected \d+ finite values, got \[nan "):
        tick.with_(obs_l1=np.nan).vector(robot.manifest["controller"]["tick"]["params"])


def test_the_loops_io_structs_are_the_manifest_and_header_layouts(arm):
    header = (ROOT / "generated" / arm.name / f"{arm.name}.h").read_text()
    for loop, fields_ in arm.manifest["sim"]["loops"].items():
        struct = io_struct(arm, loop)
        assert [name for name, _ in struct._fields_] == [f["name"] for f in fields_]
        body = re.search(r"typedef struct \{\n([^}]*)\n\} " + rf"{arm.name}_{loop}_io;", header).group(1)
        declared_c = re.findall(r"^\s*(.+?)\s*\b(\w+);", body, re.M)
        assert [(ctype.replace(" *", "*"), name) for ctype, name in declared_c] == \
            [(f["ctype"].replace(" *", "*"), f["name"]) for f in fields_]


def test_the_results_read_their_diagnostics_by_the_manifests_names(arm):
    """simulate's result names its diagnostics from the manifest's controller.diag, and
    `saturated` is the block of that name."""
    gains = gains_for_bandwidth(arm, 60.0, dt=1e-3)
    refs = [Sinusoid(0.05, 0.2, 0.5, ramp=0.1)] * arm.n
    res = simulate(arm, refs, 0.05, gains.with_(tau_max=0.01))           # saturated throughout
    ctrl = arm.manifest["controller"]
    assert res.diag.shape[1] == ctrl["diag_size"] == len(res.diag_names) * arm.n
    assert res.diag_names == ctrl["diag"] == ctrl["tick"]["diag"][-len(ctrl["diag"]):]
    k = res.diag_names.index("saturated")
    assert res.saturated.any() and np.array_equal(res.saturated, res.diag[:, k * arm.n:(k + 1) * arm.n] > 0.5)
    ftc = simulate_ftc(arm, refs, 0.05, tick_params(arm, gains))
    assert ftc.diag_names == ctrl["tick"]["diag"] and ftc.diag.shape[1] == ctrl["tick"]["diag_size"]
