"""Load and validate a robot description (TOML) for the dynamics code generator.

The file gives standard Denavit-Hartenberg parameters, link inertial data,
joint limits and joint-side LuGre friction parameters, all in SI units
(angles named ``*_deg`` are in degrees, joint limits in rad).  Frame i sits at
the distal end of link i (standard DH); ``com`` and ``inertia`` of link i are
expressed in frame i, the inertia about the centre of mass.  The joint
variable q is measured from the home pose: theta = q + theta_offset.

``inertia = [ixx, iyy, izz, ixy, ixz, iyz]`` are the entries of the symmetric
tensor I = [[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]] (URDF
convention: the off-diagonal entries are stored as they appear in the tensor,
i.e. ixy = -integral(x y dm)).

Everything is checked up front so that a bad file fails here with a one-line
message naming the file, the joint and the field, rather than as a confusing
error deep inside the symbolic derivation or the generated C.
"""

from __future__ import annotations

import hashlib
import math
import os
import re
import tomllib
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ftc_input import REQUIRED, InputError, Table, read_toml

from .friction import DEFAULT_MODEL, MODELS, FrictionModel

Friction = FrictionModel   # a joint's friction: an instance of one of codegen.friction.MODELS

__all__ = [
    "RobotFileError",
    "Friction",
    "Joint",
    "DHJoint",
    "RobotDescription",
    "load_robot",
    "parse_robot",
]


class RobotFileError(InputError):
    """A robot description file is unreadable, not TOML, or fails validation
    (an ftc_input.InputError: where, field, message)."""


@dataclass(frozen=True)
class Joint:
    """One revolute joint as the controller sees it: limits, armature, friction."""

    name: str
    armature: float
    q_min: float
    q_max: float
    qd_max: float
    tau_max: float
    friction: Friction


@dataclass(frozen=True)
class DHJoint(Joint):
    """A joint of a DH table and the link it drives (link i, frame i)."""

    a: float
    alpha_deg: float
    d: float
    theta_offset_deg: float
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class RobotDescription:
    """A validated robot description; ``sha256`` identifies the exact input."""

    name: str
    gravity: tuple[float, float, float]
    joints: tuple[Joint, ...]
    source: str
    sha256: str
    loaded_chain: Any = None   # the URDF loader's chain; None: built from the DH joints

    @cached_property
    def chain(self):
        """Kinematics and inertial data (codegen.chain.Chain), the same whatever the loader;
        built on first use, so a freshness check never imports SymPy."""
        if self.loaded_chain is not None:
            return self.loaded_chain
        from .chain import dh_chain

        return dh_chain(self.joints)

    @property
    def n(self) -> int:
        """Number of joints (degrees of freedom)."""
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)


# --------------------------------------------------------------------------
# Checks, through the shared table reader (ftc_input): every error names the
# file, the joint and the field.

# Physical ranges: a robot arm's link, from a hobby servo to an industrial arm, with room.
MAX_JOINTS = 8  # derivation time grows steeply with n: see docs/dynamics.md, "The robot file"
MASS_MAX = 1e4  # kg
INERTIA_MAX = 1e4  # kg m^2, each principal moment
LENGTH_MAX = 10.0  # m: a, d and each com coordinate
ANGLE_MAX_DEG = 360.0  # alpha_deg, theta_offset_deg
JOINT_RANGE_MAX = 4 * math.pi  # rad: |q_min|, |q_max| (two turns)
QD_MAX = 100.0  # rad/s
TAU_MAX = 1e5  # N m
ARMATURE_MAX = 1e3  # kg m^2
GRAVITY_MAX = 100.0  # m/s^2, each component

_IDENTIFIER = re.compile(r"[a-z][a-z0-9_]*")
# Names end up as C identifiers and in the generated maths, so C keywords, the C maths
# library's names and the derivation's constants are out too.
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern "
    "float for goto if inline int long register restrict return short signed "
    "sizeof static struct switch typedef union unsigned void volatile while "
    "bool true false".split()
)
_MATH_NAMES = frozenset(
    "sin cos tan asin acos atan atan2 sinh cosh tanh asinh acosh atanh exp exp2 expm1 log "
    "log10 log2 log1p pow sqrt cbrt hypot fabs abs floor ceil round trunc fmod fmin fmax "
    "fma copysign erf erfc tgamma lgamma sign sq isnan isinf nan inf pi e i oo zoo "
    "main errno math assert".split()
)

TOP_KEYS = ("robot", "joints")
ROBOT_KEYS = ("name", "gravity")
JOINT_KEYS = ("name", "a", "alpha_deg", "d", "theta_offset_deg", "mass", "com", "inertia",
              "armature", "q_min", "q_max", "qd_max", "tau_max", "friction")


# A robot's name prefixes every generated symbol, the longest by 38 characters
# (<robot>_uncertain_plant_step_casadi_real_size) and every file name: 32 keeps the symbols near
# C99's 63 guaranteed significant characters and far from a file system's 255-byte file names
# (a 300-character name failed to write its files).
ROBOT_NAME_MAX = 32


def identifier_problem(value: str) -> str | None:
    """Why `value` cannot be a name in the generated C and maths (None: it can)."""
    if not _IDENTIFIER.fullmatch(value) or value in _C_KEYWORDS:
        return f"must be a lowercase C identifier [a-z][a-z0-9_]* (not a C keyword), got {value!r}"
    if value in _MATH_NAMES or value.startswith("casadi"):
        return f"{value!r} clashes with a C maths or generated-code name; choose another"
    return None


def robot_name_problem(value: str) -> str | None:
    """Why `value` cannot be a robot's name, the prefix of every CasADi function and C symbol
    (None: it can).  CasADi refuses a function name with '__', which <name>_mass_matrix has
    when the name ends in '_'."""
    problem = identifier_problem(value)
    if problem:
        return problem
    if "__" in value or value.endswith("_"):
        return f"must not contain '__' or end in '_' (CasADi's function names may not hold '__'), got {value!r}"
    if len(value) > ROBOT_NAME_MAX:
        return f"must be at most {ROBOT_NAME_MAX} characters (it prefixes every generated symbol), got {len(value)}"
    return None


def _is_identifier(value: Any) -> bool:
    return isinstance(value, str) and identifier_problem(value) is None


def _identifier(table: Table, key: str, problem=identifier_problem) -> str:
    value = table.text(key)
    message = problem(value)
    if message:
        table.fail(key, message)
    return value


def physical_inertia(inertia: tuple[float, ...]) -> str | None:
    """The rotational inertia of a real body (or of a point or no body): positive
    semidefinite, and its principal moments satisfy the triangle inequality
    (I1 <= I2 + I3); both up to rounding of the written decimals."""
    ixx, iyy, izz, ixy, ixz, iyz = inertia
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    moments = np.linalg.eigvalsh(tensor)
    shown = ", ".join(f"{m:.6g}" for m in moments)
    tol = 1e-9 * float(np.abs(tensor).max(initial=0.0))
    if moments[0] < -tol:
        return f"must be positive semidefinite, got principal moments ({shown})"
    if moments[2] > INERTIA_MAX:
        return f"principal moments ({shown}) must be <= {INERTIA_MAX:g} kg m^2"
    if moments[2] > moments[0] + moments[1] + tol:  # eigvalsh sorts ascending
        return (
            f"principal moments ({shown}) violate the triangle inequality "
            "(each must be <= the sum of the other two)"
        )
    return None


def _read_friction(joint: Table, where: str) -> FrictionModel:
    """[joints.friction]: `model` (default DEFAULT_MODEL) and that model's parameters, each
    checked against its schema (codegen.friction)."""
    raw = joint.raw("friction")
    kind = raw.get("model", DEFAULT_MODEL) if isinstance(raw, dict) else DEFAULT_MODEL
    model = MODELS.get(kind) if isinstance(kind, str) else None
    keys = ("model",) + (tuple(p.name for p in model.parameters) if model else tuple(raw))
    table = joint.table("friction", keys, where=f"{where}.friction")
    table.text("model", DEFAULT_MODEL, choices=tuple(MODELS))
    values = {p.name: table.number(p.name, **p.bounds()) for p in model.parameters}
    friction = model(**values)
    problem = friction.check()
    if problem:
        table.fail(*problem)
    return friction


def _read_joint(raw: Any, index: int, source: str) -> Joint:
    name = raw.get("name") if isinstance(raw, dict) else None
    # Name the joint in messages only once its name is known to be sane.
    where = f"{source}: joints[{index}]" + (f" ({name})" if _is_identifier(name) else "")
    table = Table(raw, where, JOINT_KEYS, RobotFileError)
    fields: dict[str, Any] = {"name": _identifier(table, "name")}
    for key, bounds in (("a", {"low": -LENGTH_MAX, "high": LENGTH_MAX}),
                        ("alpha_deg", {"low": -ANGLE_MAX_DEG, "high": ANGLE_MAX_DEG}),
                        ("d", {"low": -LENGTH_MAX, "high": LENGTH_MAX}),
                        ("theta_offset_deg", {"low": -ANGLE_MAX_DEG, "high": ANGLE_MAX_DEG}),
                        ("mass", {"low": 0.0, "high": MASS_MAX})):
        fields[key] = table.number(key, **bounds)
    fields["com"] = table.numbers("com", size=3, low=-LENGTH_MAX, high=LENGTH_MAX)
    fields["inertia"] = table.numbers("inertia", size=6)
    problem = physical_inertia(fields["inertia"])
    if problem:
        table.fail("inertia", problem)
    if fields["mass"] == 0 and any(fields["inertia"]):
        table.fail("inertia", "must be 0 for a massless link (mass = 0)")
    common = read_joint_common(table, fields.pop("name"), where)
    return DHJoint(**vars(common), **fields)


def read_joint_common(table: Table, name: str, where: str, defaults: dict | None = None) -> Joint:
    """The loader-independent part of a joint: armature, limits and friction (a URDF
    loader passes the URDF's values as defaults)."""
    defaults = defaults or {}
    given = lambda key: defaults.get(key, REQUIRED)  # noqa: E731
    fields: dict[str, Any] = {"name": name}
    fields["armature"] = table.number("armature", given("armature"), low=0.0, high=ARMATURE_MAX)
    for key in ("q_min", "q_max"):
        fields[key] = table.number(key, given(key), low=-JOINT_RANGE_MAX, high=JOINT_RANGE_MAX)
    fields["qd_max"] = table.number("qd_max", given("qd_max"), above=0.0, high=QD_MAX)
    fields["tau_max"] = table.number("tau_max", given("tau_max"), above=0.0, high=TAU_MAX)
    if not fields["q_min"] < fields["q_max"]:
        table.fail("q_min", f"must be < q_max ({fields['q_max']!r}), got {fields['q_min']!r}")
    fields["friction"] = (_read_friction(table, where) if table.has("friction") or "friction" not in defaults
                          else defaults["friction"])
    return Joint(**fields)


def _read_robot(doc: dict, source: str, sha256: str) -> RobotDescription:
    if isinstance(doc.get("robot"), dict) and "urdf" in doc["robot"]:
        from .urdf_description import from_toml

        return from_toml(doc, source, sha256)
    top = Table(doc, f"{source}: top level", TOP_KEYS, RobotFileError)
    robot = top.table("robot", ROBOT_KEYS, where=f"{source}: [robot]")
    name = _identifier(robot, "name", robot_name_problem)
    gravity = robot.numbers("gravity", size=3, low=-GRAVITY_MAX, high=GRAVITY_MAX)
    raw_joints = top.tables("joints")
    if not raw_joints:
        top.fail("joints", "must have at least 1 joint, got an empty array")
    if len(raw_joints) > MAX_JOINTS:
        top.fail("joints", f"{len(raw_joints)} joints: at most {MAX_JOINTS} (the symbolic derivation's time "
                           "grows steeply with the joint count; see docs/dynamics.md)")
    joints: list[Joint] = []
    for index, raw in enumerate(raw_joints):
        joint = _read_joint(raw, index, source)
        for other_index, other in enumerate(joints):
            if other.name == joint.name:
                raise RobotFileError(f"{source}: joints[{index}] ({joint.name})", "name",
                                     f"duplicate of joints[{other_index}]")
        joints.append(joint)
    return RobotDescription(name=name, gravity=gravity, joints=tuple(joints), source=source, sha256=sha256)


def _parse(text: str, source: str, sha256: str) -> RobotDescription:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(source, None, f"not valid TOML: {exc}") from None
    return _read_robot(doc, source, sha256)


def parse_robot(text: str, source: str = "<string>") -> RobotDescription:
    """Parse and validate a robot description given as TOML text.

    ``source`` names the text in error messages; ``sha256`` is taken over
    ``text.encode()`` (UTF-8)."""
    return _parse(text, source, hashlib.sha256(text.encode()).hexdigest())


def load_robot(path: str | os.PathLike) -> RobotDescription:
    """Read, parse and validate a robot description file.

    ``sha256`` is taken over the file's raw bytes so generated code can record
    exactly which description it was built from."""
    source = os.fspath(path)
    if isinstance(source, bytes):
        source = os.fsdecode(source)
    doc, data = read_toml(source, source, RobotFileError)
    return _read_robot(doc, source, hashlib.sha256(data).hexdigest())
