"""Tests for codegen.robot_description: the shipped files load, and every kind
of malformed input is rejected with a message naming file, joint and field."""

import copy
import dataclasses
import hashlib
import json
import math
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

from codegen.__main__ import main  # noqa: E402
from codegen.pipeline import check_moved_inertia  # noqa: E402
from codegen.robot_description import (  # noqa: E402
    Friction,
    Joint,
    RobotDescription,
    RobotFileError,
    load_robot,
    parse_robot,
)

ED7220C = ROOT / "codegen" / "robots" / "ed7220c.toml"
PLANAR2 = ROOT / "tests" / "robots" / "planar2.toml"
ED_TEXT = ED7220C.read_text()


# ---------------------------------------------------------------- tiny TOML writer
def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)  # nan / inf / -inf are valid TOML floats
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def _is_array_of_tables(v):
    return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)


def dumps(table, prefix=""):
    """Serialise a dict as TOML: scalars first, then [tables] and [[arrays]]."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in table.items()
             if not isinstance(v, dict) and not _is_array_of_tables(v)]
    for k, v in table.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict):
            lines += [f"[{path}]", dumps(v, path + ".")]
        elif _is_array_of_tables(v):
            for item in v:
                lines += [f"[[{path}]]", dumps(item, path + ".")]
    return "\n".join(lines)


def ed_doc():
    return tomllib.loads(ED_TEXT)


# ---------------------------------------------------------------- good files
def test_ed7220c_loads():
    r = load_robot(ED7220C)
    assert isinstance(r, RobotDescription)
    assert r.name == "ed7220c"
    assert r.n == 5
    assert r.joint_names == ("waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll")
    assert r.gravity == (0.0, 0.0, -9.81)
    waist, shoulder, elbow, wrist_pitch, wrist_roll = r.joints
    assert (waist.a, waist.alpha_deg, waist.d) == (0.022, -90.0, 0.140)
    assert shoulder.theta_offset_deg == -90.0 and elbow.theta_offset_deg == 90.0
    assert wrist_roll.d == 0.140
    assert shoulder.q_min == pytest.approx(math.radians(-125), abs=1e-4)
    assert wrist_pitch.q_max == pytest.approx(math.radians(220), abs=1e-4)
    assert shoulder.inertia == (0.0021, 0.0112, 0.0112, 0.0, 0.0, 0.0)
    assert elbow.com == (-0.109, 0.0, 0.0)
    assert isinstance(waist.friction, Friction)
    assert waist.friction.sigma0 == 1500.0 and waist.friction.stribeck_exponent == 2.0
    assert shoulder.friction.fs == pytest.approx(1.5 * shoulder.friction.fc)
    assert r.source == str(ED7220C)
    assert r.sha256 == hashlib.sha256(ED7220C.read_bytes()).hexdigest()
    assert len(r.sha256) == 64 and all(c in "0123456789abcdef" for c in r.sha256)


def test_sha256_tracks_text():
    a = parse_robot(ED_TEXT)
    b = parse_robot(ED_TEXT + "\n# a comment\n")
    assert a.sha256 == hashlib.sha256(ED_TEXT.encode()).hexdigest()
    assert a.sha256 != b.sha256
    assert dataclasses.replace(a, sha256=b.sha256) == b  # same content otherwise
    assert a.source == "<string>"


def test_planar2_loads():
    r = load_robot(PLANAR2)
    assert r.n == 2 and r.joint_names == ("j1", "j2")
    assert r.gravity == (0.0, -9.81, 0.0)
    for j, (a, m) in zip(r.joints, [(0.5, 2.0), (0.4, 1.5)]):
        assert (j.a, j.mass, j.alpha_deg, j.d, j.armature) == (a, m, 0.0, 0.0, 0.0)
        assert j.com == (-a / 2, 0.0, 0.0)
        assert j.inertia[2] == pytest.approx(m * a**2 / 12)


def test_results_are_frozen_and_typed():
    r = parse_robot(ED_TEXT)
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.joints[0].mass = 1.0
    assert isinstance(r.joints, tuple) and isinstance(r.joints[0], Joint)
    assert isinstance(r.gravity, tuple) and isinstance(r.joints[0].inertia, tuple)


def test_integers_accepted_as_floats():
    doc = ed_doc()
    doc["joints"][0]["mass"] = 6
    doc["robot"]["gravity"] = [0, 0, -10]
    r = parse_robot(dumps(doc))
    assert r.joints[0].mass == 6.0 and type(r.joints[0].mass) is float
    assert r.gravity == (0.0, 0.0, -10.0) and all(type(g) is float for g in r.gravity)


def test_writer_round_trips():
    assert tomllib.loads(dumps(ed_doc())) == ed_doc()
    assert dataclasses.replace(parse_robot(dumps(ed_doc())), sha256="") == \
        dataclasses.replace(parse_robot(ED_TEXT), sha256="")


# ---------------------------------------------------------------- malformed input
DELETE = object()


def _edit(doc, path, value):
    *parents, last = path
    for key in parents:
        doc = doc[key]
    if value is DELETE:
        del doc[last]
    else:
        doc[last] = value


BAD = [
    # id, path into the document, new value (or DELETE), expected message fragments
    # missing
    ("missing-robot", ("robot",), DELETE, ["top level", "field 'robot'", "missing"]),
    ("missing-joints", ("joints",), DELETE, ["top level", "field 'joints'", "missing"]),
    ("missing-robot-name", ("robot", "name"), DELETE, ["[robot]: field 'name': missing"]),
    ("missing-gravity", ("robot", "gravity"), DELETE, ["[robot]: field 'gravity': missing"]),
    ("missing-mass", ("joints", 2, "mass"), DELETE, ["joints[2] (elbow): field 'mass': missing"]),
    ("missing-friction", ("joints", 4, "friction"), DELETE,
     ["joints[4] (wrist_roll): field 'friction': missing"]),
    ("missing-vs", ("joints", 1, "friction", "vs"), DELETE,
     ["joints[1] (shoulder).friction: field 'vs': missing"]),
    ("missing-joint-name", ("joints", 3, "name"), DELETE, ["joints[3]: field 'name': missing"]),
    # wrong type
    ("mass-string", ("joints", 2, "mass"), "1.6",
     ["joints[2] (elbow): field 'mass'", "must be a number"]),
    ("mass-bool", ("joints", 2, "mass"), True,
     ["joints[2] (elbow): field 'mass'", "must be a number", "boolean"]),
    ("com-length-2", ("joints", 1, "com"), [0.1, 0.0],
     ["joints[1] (shoulder): field 'com'", "array of 3 numbers"]),
    ("com-element-string", ("joints", 1, "com"), [0.1, "x", 0.0],
     ["joints[1] (shoulder): field 'com'", "element 1", "must be a number"]),
    ("inertia-length-5", ("joints", 0, "inertia"), [0.1, 0.1, 0.1, 0.0, 0.0],
     ["joints[0] (waist): field 'inertia'", "array of 6 numbers"]),
    ("gravity-scalar", ("robot", "gravity"), -9.81, ["[robot]: field 'gravity'", "array of 3"]),
    ("friction-not-table", ("joints", 0, "friction"), [1.0, 2.0],
     ["joints[0] (waist): field 'friction'", "must be a table"]),
    ("robot-not-table", ("robot",), "ed7220c", ["top level", "field 'robot'", "must be a table"]),
    ("joints-not-array", ("joints",), {"name": "waist"},
     ["top level", "field 'joints'", "array of tables"]),
    ("name-not-string", ("robot", "name"), 7, ["[robot]: field 'name'", "must be a string"]),
    # unknown keys
    ("unknown-top", ("extra",), 1, ["top level: unknown key 'extra'"]),
    ("unknown-robot", ("robot", "colour"), "red", ["[robot]: unknown key 'colour'"]),
    ("unknown-joint", ("joints", 3, "backlash"), 0.01,
     ["joints[3] (wrist_pitch): unknown key 'backlash'"]),
    ("unknown-friction", ("joints", 1, "friction", "sigma3"), 1.0,
     ["joints[1] (shoulder).friction: unknown key 'sigma3'"]),
    # out of range
    ("negative-mass", ("joints", 2, "mass"), -1.0,
     ["joints[2] (elbow): field 'mass': must be >= 0, got -1.0"]),
    ("zero-mass-with-inertia", ("joints", 2, "mass"), 0.0,
     ["joints[2] (elbow): field 'inertia': must be 0 for a massless link (mass = 0)"]),
    ("zero-mass-int-with-inertia", ("joints", 2, "mass"), 0,
     ["joints[2] (elbow): field 'inertia': must be 0 for a massless link"]),
    ("negative-armature", ("joints", 0, "armature"), -0.01,
     ["joints[0] (waist): field 'armature': must be >= 0"]),
    ("zero-qd-max", ("joints", 4, "qd_max"), 0.0,
     ["joints[4] (wrist_roll): field 'qd_max': must be > 0"]),
    ("negative-tau-max", ("joints", 4, "tau_max"), -2.0,
     ["joints[4] (wrist_roll): field 'tau_max': must be > 0"]),
    ("zero-sigma0", ("joints", 0, "friction", "sigma0"), 0.0,
     ["joints[0] (waist).friction: field 'sigma0': must be > 0"]),
    ("negative-sigma1", ("joints", 0, "friction", "sigma1"), -1.0,
     ["joints[0] (waist).friction: field 'sigma1': must be >= 0"]),
    ("zero-vs", ("joints", 0, "friction", "vs"), 0.0,
     ["joints[0] (waist).friction: field 'vs': must be > 0"]),
    ("zero-exponent", ("joints", 0, "friction", "stribeck_exponent"), 0.0,
     ["joints[0] (waist).friction: field 'stribeck_exponent': must be > 0"]),
    ("fs-below-fc", ("joints", 0, "friction", "fs"), 0.5,
     ["joints[0] (waist).friction: field 'fs': must be >= fc (1.0), got 0.5"]),
    ("q-min-above-max", ("joints", 0, "q_min"), 3.0,
     ["joints[0] (waist): field 'q_min': must be < q_max (2.7053), got 3.0"]),
    ("q-min-equals-max", ("joints", 0, "q_min"), 2.7053,
     ["joints[0] (waist): field 'q_min': must be < q_max (2.7053), got 2.7053"]),
    # inertia physically impossible
    ("inertia-indefinite", ("joints", 2, "inertia"), [1.0, 1.0, 1.0, 2.0, 0.0, 0.0],
     ["joints[2] (elbow): field 'inertia'", "positive semidefinite"]),
    ("inertia-negative-diag", ("joints", 2, "inertia"), [-0.001, 0.0068, 0.0068, 0.0, 0.0, 0.0],
     ["joints[2] (elbow): field 'inertia'", "positive semidefinite"]),
    ("inertia-thin-rod-too-thin", ("joints", 2, "inertia"), [0.0, 0.0068, 0.0067, 0.0, 0.0, 0.0],
     ["joints[2] (elbow): field 'inertia'", "triangle inequality"]),
    ("inertia-triangle", ("joints", 2, "inertia"), [1.0, 1.0, 3.0, 0.0, 0.0, 0.0],
     ["joints[2] (elbow): field 'inertia'", "triangle inequality"]),
    # non-finite
    ("mass-nan", ("joints", 1, "mass"), math.nan,
     ["joints[1] (shoulder): field 'mass'", "must be finite", "nan"]),
    ("com-inf", ("joints", 1, "com"), [0.0, math.inf, 0.0],
     ["joints[1] (shoulder): field 'com'", "element 1", "must be finite"]),
    ("gravity-nan", ("robot", "gravity"), [0.0, 0.0, math.nan],
     ["[robot]: field 'gravity'", "must be finite"]),
    ("fc-neg-inf", ("joints", 3, "friction", "fc"), -math.inf,
     ["joints[3] (wrist_pitch).friction: field 'fc'", "must be finite"]),
    # names
    ("robot-name-upper", ("robot", "name"), "ED7220C", ["[robot]: field 'name'", "C identifier"]),
    ("joint-name-dash", ("joints", 3, "name"), "wrist-pitch",
     ["joints[3]: field 'name'", "C identifier", "'wrist-pitch'"]),
    ("joint-name-digit", ("joints", 0, "name"), "1waist", ["joints[0]: field 'name'", "C identifier"]),
    ("joint-name-empty", ("joints", 0, "name"), "", ["joints[0]: field 'name'", "C identifier"]),
    ("joint-name-keyword", ("joints", 0, "name"), "int", ["joints[0]: field 'name'", "C keyword"]),
    ("robot-name-double-underscore", ("robot", "name"), "ed__7220c",
     ["[robot]: field 'name': must not contain '__' or end in '_'", "'ed__7220c'"]),
    ("robot-name-trailing-underscore", ("robot", "name"), "ed7220c_",
     ["[robot]: field 'name': must not contain '__' or end in '_'"]),
    ("robot-name-too-long", ("robot", "name"), "e" * 33,
     ["[robot]: field 'name': must be at most 32 characters", "got 33"]),
    ("duplicate-name", ("joints", 2, "name"), "shoulder",
     ["joints[2] (shoulder): field 'name': duplicate of joints[1]"]),
    ("no-joints", ("joints",), [], ["top level", "field 'joints'", "at least 1 joint"]),
]


@pytest.mark.parametrize("path, value, fragments", [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_malformed_file(tmp_path, path, value, fragments):
    doc = copy.deepcopy(ed_doc())
    _edit(doc, path, value)
    bad = tmp_path / "bad.toml"
    bad.write_text(dumps(doc))
    with pytest.raises(RobotFileError) as info:
        load_robot(bad)
    message = str(info.value)
    assert message.startswith(f"{bad}: ")
    assert "\n" not in message
    for fragment in fragments:
        assert fragment in message


def test_same_messages_from_text():
    doc = ed_doc()
    doc["joints"][2]["mass"] = -1.0
    with pytest.raises(RobotFileError, match=r"^robots/bad\.toml: joints\[2\] \(elbow\): "
                       r"field 'mass': must be >= 0, got -1\.0$"):
        parse_robot(dumps(doc), source="robots/bad.toml")


def test_string_replaced_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(ED_TEXT.replace("mass = 1.6 ", 'mass = "heavy" ', 1))
    with pytest.raises(RobotFileError, match=r"joints\[2\] \(elbow\): field 'mass': must be a number"):
        load_robot(bad)


def test_invalid_toml(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(ED_TEXT.replace("mass = 6.0", "mass = = 6.0", 1))
    with pytest.raises(RobotFileError) as info:
        load_robot(bad)
    assert str(info.value).startswith(f"{bad}: not valid TOML: ")
    assert "line" in str(info.value)


def test_not_utf8(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b'[robot]\nname = "\xff"\n')
    with pytest.raises(RobotFileError, match="not valid TOML"):
        load_robot(bad)


def test_missing_file(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(RobotFileError) as info:
        load_robot(missing)
    assert str(info.value).startswith(f"{missing}: cannot read: ")


def test_error_is_a_value_error():
    assert issubclass(RobotFileError, ValueError)


# ---------------------------------------------------------------- a singular mass matrix
PLANAR2_TEXT = PLANAR2.read_text()
J2_INERTIA, NO_INERTIA = "inertia = [1e-4, 0.02, 0.02, 0.0, 0.0, 0.0]", "inertia = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]"


@pytest.mark.parametrize("edit", [
    ("mass = 1.5", "mass = 0.0"),                               # link 2 massless
    ("com = [-0.2, 0.0, 0.0]", "com = [-0.4, 0.0, 0.0]"),       # a point mass on joint 2's axis
], ids=["massless-tip", "point-mass-on-axis"])
def test_a_joint_that_moves_no_inertia_is_refused_before_the_derivation(edit):
    """M_22 = 0 at every pose: the derivation crashed dividing by zero (exit 3)."""
    text = PLANAR2_TEXT.replace(J2_INERTIA, NO_INERTIA)
    robot = parse_robot(text.replace(*edit), source="robots/bad.toml")
    with pytest.raises(RobotFileError, match=r"^robots/bad\.toml: joints\[1\] \(j2\): moves no inertia .* "
                                             r"no armature, so the mass matrix is singular"):
        check_moved_inertia(robot)
    with_rotor = dataclasses.replace(robot.joints[1], armature=0.01)       # a rotor inertia: M_22 > 0
    check_moved_inertia(dataclasses.replace(robot, joints=(robot.joints[0], with_rotor)))


def test_real_arms_move_inertia_at_every_joint():
    for path in [ED7220C, PLANAR2, ROOT / "codegen" / "robots" / "ur5.toml"]:
        check_moved_inertia(load_robot(path))


def test_cli_refuses_a_singular_arm_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(PLANAR2_TEXT.replace("mass = 1.5", "mass = 0.0").replace(J2_INERTIA, NO_INERTIA))
    assert main([str(bad), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    assert capsys.readouterr().err.startswith(f"error: {bad}: joints[1] (j2): moves no inertia")


# ---------------------------------------------------------------- the command line
def test_two_robots_of_one_name_are_refused_before_anything_is_generated(tmp_path, capsys):
    first, second = tmp_path / "a.toml", tmp_path / "b.toml"
    first.write_text(PLANAR2_TEXT)
    second.write_text(PLANAR2_TEXT.replace("mass = 2.0", "mass = 2"))
    out = tmp_path / "out"
    assert main([str(first), str(second), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"error: {second}: robot name 'planar2' is also {first}'s: both would write the same "
                   "folder; give them different names")
    assert not (out / "planar2").exists()


def test_an_unwritable_out_or_urdf_is_one_line_naming_the_option(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("")
    assert main([str(PLANAR2), "--out", str(afile), "--quiet"]) == 2
    assert main([str(PLANAR2), "--out", str(afile / "sub"), "--quiet"]) == 2
    assert main([str(PLANAR2), "--urdf", str(tmp_path), "--quiet"]) == 2
    assert main([str(PLANAR2), "--urdf", str(tmp_path / "no" / "a.urdf"), "--quiet"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [
        f"error: --out {afile}: cannot write there: File exists",
        f"error: --out {afile / 'sub'}: cannot write there: Not a directory",
        f"error: --urdf {tmp_path}: cannot write there: Is a directory",
        f"error: --urdf {tmp_path / 'no' / 'a.urdf'}: cannot write there: No such file or directory"]
