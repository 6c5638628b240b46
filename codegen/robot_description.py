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
from typing import Any, Callable

import numpy as np

__all__ = [
    "RobotFileError",
    "Friction",
    "Joint",
    "DHJoint",
    "RobotDescription",
    "load_robot",
    "parse_robot",
]


class RobotFileError(ValueError):
    """A robot description file is unreadable, not TOML, or fails validation."""


@dataclass(frozen=True)
class Friction:
    """Joint-side LuGre friction parameters (Canudas de Wit et al. 1995)."""

    sigma0: float  # bristle stiffness, N m / rad
    sigma1: float  # bristle damping, N m s / rad
    sigma2: float  # viscous friction, N m s / rad
    fc: float  # Coulomb level, N m
    fs: float  # static (stiction) level, N m
    vs: float  # Stribeck velocity, rad / s
    stribeck_exponent: float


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
# Value parsers: raw TOML value -> Python value, or _Invalid(message).


class _Invalid(Exception):
    """Internal: a value is wrong; the message lacks file/joint/field context."""


_IDENTIFIER = re.compile(r"[a-z][a-z0-9_]*")
# Names end up as C identifiers in generated code, so C keywords are out too.
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern "
    "float for goto if inline int long register restrict return short signed "
    "sizeof static struct switch typedef union unsigned void volatile while "
    "bool true false".split()
)
_TOML_TYPE = {bool: "boolean", int: "integer", float: "float", str: "string",
              list: "array", dict: "table"}


def _describe(value: Any) -> str:
    """Short one-line description of a raw value, for error messages."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{_TOML_TYPE.get(type(value), type(value).__name__)} {text}"


def _number(value: Any) -> float:
    # bool is a subclass of int in Python, but `mass = true` is a mistake.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Invalid(f"must be a number, got {_describe(value)}")
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not math.isfinite(x):
        raise _Invalid(f"must be finite, got {value!r}")
    return x


def _vector(length: int) -> Callable[[Any], tuple[float, ...]]:
    def parse(value: Any) -> tuple[float, ...]:
        if not isinstance(value, list) or len(value) != length:
            raise _Invalid(f"must be an array of {length} numbers, got {_describe(value)}")
        out = []
        for k, item in enumerate(value):
            try:
                out.append(_number(item))
            except _Invalid as exc:
                raise _Invalid(f"element {k}: {exc}") from None
        return tuple(out)

    return parse


def _is_identifier(value: Any) -> bool:
    return isinstance(value, str) and bool(_IDENTIFIER.fullmatch(value)) \
        and value not in _C_KEYWORDS


def _identifier(value: Any) -> str:
    if not isinstance(value, str):
        raise _Invalid(f"must be a string, got {_describe(value)}")
    if not _is_identifier(value):
        raise _Invalid(
            f"must be a lowercase C identifier [a-z][a-z0-9_]* (not a C keyword), got {value!r}"
        )
    return value


def _table(value: Any) -> dict:
    if not isinstance(value, dict):
        raise _Invalid(f"must be a table, got {_describe(value)}")
    return value


def _array_of_tables(value: Any) -> list:
    if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
        raise _Invalid(f"must be an array of tables ([[joints]]), got {_describe(value)}")
    if not value:
        raise _Invalid("must have at least 1 joint, got an empty array")
    return value


# --------------------------------------------------------------------------
# Constraints: parsed value -> None if fine, else a message.


def _positive(x: float) -> str | None:
    return None if x > 0 else f"must be > 0, got {x!r}"


def _nonnegative(x: float) -> str | None:
    return None if x >= 0 else f"must be >= 0, got {x!r}"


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
    if moments[2] > moments[0] + moments[1] + tol:  # eigvalsh sorts ascending
        return (
            f"principal moments ({shown}) violate the triangle inequality "
            "(each must be <= the sum of the other two)"
        )
    return None


# --------------------------------------------------------------------------
# Schema: per table, the ordered fields (key, parser, constraint or None).

_Spec = tuple[tuple[str, Callable[[Any], Any], Callable[[Any], str | None] | None], ...]

_TOP_FIELDS: _Spec = (
    ("robot", _table, None),
    ("joints", _array_of_tables, None),
)

_ROBOT_FIELDS: _Spec = (
    ("name", _identifier, None),
    ("gravity", _vector(3), None),
)

_JOINT_FIELDS: _Spec = (
    ("name", _identifier, None),
    ("a", _number, None),
    ("alpha_deg", _number, None),
    ("d", _number, None),
    ("theta_offset_deg", _number, None),
    ("mass", _number, _nonnegative),
    ("com", _vector(3), None),
    ("inertia", _vector(6), physical_inertia),
    ("armature", _number, _nonnegative),
    ("q_min", _number, None),
    ("q_max", _number, None),
    ("qd_max", _number, _positive),
    ("tau_max", _number, _positive),
    ("friction", _table, None),
)

_FRICTION_FIELDS: _Spec = (
    ("sigma0", _number, _positive),
    ("sigma1", _number, _nonnegative),
    ("sigma2", _number, _nonnegative),
    ("fc", _number, _positive),
    ("fs", _number, None),  # checked against fc below
    ("vs", _number, _positive),
    ("stribeck_exponent", _number, _positive),
)


def _read_table(raw: dict, spec: _Spec, where: str) -> dict[str, Any]:
    """Check `raw` against `spec`: no unknown keys, none missing, each value
    of the right type and within its constraint. `where` prefixes errors."""
    allowed = [key for key, _, _ in spec]
    for key in raw:
        if key not in allowed:
            raise RobotFileError(
                f"{where}: unknown key {key!r} (allowed: {', '.join(allowed)})"
            )
    values = {}
    for key, parse, check in spec:
        if key not in raw:
            raise RobotFileError(f"{where}: field {key!r}: missing")
        try:
            value = parse(raw[key])
        except _Invalid as exc:
            raise RobotFileError(f"{where}: field {key!r}: {exc}") from None
        problem = check(value) if check else None
        if problem:
            raise RobotFileError(f"{where}: field {key!r}: {problem}")
        values[key] = value
    return values


def _read_joint(raw: dict, index: int, source: str) -> Joint:
    name = raw.get("name")
    # Name the joint in messages only once its name is known to be sane.
    where = f"{source}: joints[{index}]" + (f" ({name})" if _is_identifier(name) else "")

    fields = _read_table(raw, _JOINT_FIELDS, where)
    if fields["mass"] == 0 and any(fields["inertia"]):
        raise RobotFileError(f"{where}: field 'inertia': must be 0 for a massless link (mass = 0)")
    common = finish_joint(fields["name"], fields, where)
    link = {k: fields[k] for k in ("a", "alpha_deg", "d", "theta_offset_deg", "mass", "com", "inertia")}
    return DHJoint(**vars(common), **link)


def finish_joint(name: str, fields: dict, where: str) -> Joint:
    """The loader-independent part of a joint, from parsed fields: limits and friction."""
    if not fields["q_min"] < fields["q_max"]:
        raise RobotFileError(
            f"{where}: field 'q_min': must be < q_max ({fields['q_max']!r}), "
            f"got {fields['q_min']!r}"
        )
    friction = _read_table(fields["friction"], _FRICTION_FIELDS, f"{where}.friction")
    if not friction["fs"] >= friction["fc"]:
        raise RobotFileError(
            f"{where}.friction: field 'fs': must be >= fc ({friction['fc']!r}), "
            f"got {friction['fs']!r}"
        )
    return Joint(name=name, armature=fields["armature"], q_min=fields["q_min"], q_max=fields["q_max"],
                 qd_max=fields["qd_max"], tau_max=fields["tau_max"], friction=Friction(**friction))


def _read_robot(doc: dict, source: str, sha256: str) -> RobotDescription:
    if isinstance(doc.get("robot"), dict) and "urdf" in doc["robot"]:
        from .urdf_description import from_toml

        joints = doc.get("joints", [])
        for key in doc:
            if key not in ("robot", "joints"):
                raise RobotFileError(f"{source}: top level: unknown key {key!r} (allowed: robot, joints)")
        if not isinstance(joints, list):
            raise RobotFileError(f"{source}: top level: field 'joints': must be an array of tables")
        return from_toml(doc["robot"], joints, source, sha256)
    top = _read_table(doc, _TOP_FIELDS, f"{source}: top level")
    robot = _read_table(top["robot"], _ROBOT_FIELDS, f"{source}: [robot]")
    joints: list[Joint] = []
    for index, raw in enumerate(top["joints"]):
        joint = _read_joint(raw, index, source)
        for other_index, other in enumerate(joints):
            if other.name == joint.name:
                raise RobotFileError(
                    f"{source}: joints[{index}] ({joint.name}): field 'name': "
                    f"duplicate of joints[{other_index}]"
                )
        joints.append(joint)
    return RobotDescription(
        name=robot["name"],
        gravity=robot["gravity"],
        joints=tuple(joints),
        source=source,
        sha256=sha256,
    )


def _parse(text: str, source: str, sha256: str) -> RobotDescription:
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(f"{source}: not valid TOML: {exc}") from None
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
    try:
        with open(source, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise RobotFileError(f"{source}: cannot read: {exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RobotFileError(f"{source}: not valid TOML: not UTF-8 text ({exc})") from None
    return _parse(text, source, hashlib.sha256(data).hexdigest())
