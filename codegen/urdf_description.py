"""A robot description from a URDF: the chain from codegen.urdf, plus what URDF lacks.

Either straight from the command line (`python -m codegen ARM.urdf --tip LINK`), or from a
robot TOML that references the URDF and adds per joint what the URDF lacks or gets wrong:

    [robot]
    name = "ur5"                 # optional: default the URDF's robot name
    urdf = "ur5.urdf"            # relative to this file
    tip = "tool0"
    base = "base_link"           # optional: default the URDF's root link
    gravity = [0.0, 0.0, -9.81]  # optional, base frame

    [[joints]]                   # optional, any joint of the chain by its URDF name
    name = "shoulder_pan_joint"
    armature = 0.1               # any of armature, q_min, q_max, qd_max, tau_max
    [joints.friction]            # a full LuGre table, as in a DH file
    ...

Defaults per joint: armature 0; q_min/q_max from <limit lower upper> (a continuous joint:
+-CONTINUOUS_RANGE); qd_max and tau_max from <limit velocity effort>; friction a LuGre
model with the URDF's viscous <dynamics damping> and Coulomb <dynamics friction> (at least
MIN_COULOMB, so that the Stribeck curve stays positive), stiction equal to Coulomb and
bristles stiff enough for PRESLIDING rad of pre-sliding.
"""
from __future__ import annotations

import hashlib
import math
import os
import re
from pathlib import Path

from .urdf import UrdfError, parse_urdf

CONTINUOUS_RANGE = 2 * math.pi     # rad either way for a continuous joint
MIN_COULOMB = 1e-3                 # N m
PRESLIDING = 1e-3                  # rad
STRIBECK_VELOCITY = 0.05           # rad/s
JOINT_OVERRIDES = ("armature", "q_min", "q_max", "qd_max", "tau_max", "friction")


def identifier(name: str) -> str:
    """A URDF name as a lowercase C identifier (the names downstream code sees), with no '__'
    and no trailing '_' (CasADi refuses '__' in the function names a robot name prefixes)."""
    out = re.sub(r"[^a-z0-9_]", "_", name.lower())
    out = out if re.match(r"[a-z]", out) else "j_" + out
    return re.sub(r"__+", "_", out).rstrip("_") or "j"


def _default_friction(damping: float, friction: float):
    from .friction import LuGre

    fc = max(friction, MIN_COULOMB)
    return LuGre(sigma0=fc / PRESLIDING, sigma1=0.0, sigma2=max(damping, 0.0), fc=fc, fs=fc,
                    vs=STRIBECK_VELOCITY, stribeck_exponent=2.0)


def describe(urdf_text: str, urdf_source: str, tip: str, base: str | None, name: str | None,
             gravity, overrides: list, source: str, sha256: str):
    """The RobotDescription of a URDF chain with per-joint `overrides` (raw TOML tables)."""
    from ftc_input import Table

    from . import robot_description as rd

    try:
        arm = parse_urdf(urdf_text, urdf_source, tip, base)
    except UrdfError as exc:
        raise rd.RobotFileError(urdf_source, None, str(exc).removeprefix(f"{urdf_source}: ")) from None
    by_name = {j.name: j for j in arm.joints}
    given = {}
    for index, raw in enumerate(overrides):
        where = f"{source}: joints[{index}]"
        joint_name = raw.get("name") if isinstance(raw, dict) else None
        if joint_name not in by_name:
            raise rd.RobotFileError(where, "name", f"must name a chain joint of the URDF "
                                    f"({', '.join(by_name)}), got {joint_name!r}")
        table = Table(raw, f"{where} ({joint_name})", ("name",) + JOINT_OVERRIDES, rd.RobotFileError)
        if joint_name in given:
            table.fail("name", "given twice")
        given[joint_name] = table
    joints = []
    for j in arm.joints:
        where = f"{source}: joint {j.name}"
        table = given.get(j.name) or Table({}, where, JOINT_OVERRIDES, rd.RobotFileError)
        for key, urdf_attr, value in (("qd_max", "velocity", j.velocity), ("tau_max", "effort", j.effort)):
            if not table.has(key) and (value is None or value == 0):     # URDFs write 0 for unknown
                raise rd.RobotFileError(where, key, f"the URDF gives no <limit {urdf_attr}>; "
                                        f"give {key} in a [[joints]] table of a robot TOML")
            if not table.has(key) and value < 0:
                raise rd.RobotFileError(where, key, f"the URDF's <limit {urdf_attr}> must be > 0, got "
                                        f"{value!r}; fix it, or give {key} in a [[joints]] table of a robot TOML")
        defaults = {"armature": 0.0,
                    "q_min": -CONTINUOUS_RANGE if j.lower is None else j.lower,
                    "q_max": CONTINUOUS_RANGE if j.upper is None else j.upper,
                    "qd_max": j.velocity, "tau_max": j.effort,
                    "friction": _default_friction(j.damping, j.friction)}
        joints.append(rd.read_joint_common(table, identifier(j.name), table.where, defaults))
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise rd.RobotFileError(source, None, f"joint names clash once made C identifiers: {', '.join(names)}")
    chain = type(arm.chain)(tuple(type(c)(identifier(c.name), c.rotation, c.translation, c.axis, c.link)
                                  for c in arm.chain.joints))
    return rd.RobotDescription(name=name or _robot_name(arm.name, urdf_source), gravity=tuple(gravity),
                               joints=tuple(joints), source=source, sha256=sha256, loaded_chain=chain)


def _robot_name(urdf_name: str, urdf_source: str) -> str:
    """The URDF's <robot name> as the robot's name, a C identifier."""
    from .robot_description import RobotFileError, robot_name_problem

    name = identifier(urdf_name)
    problem = robot_name_problem(name)
    if problem:
        raise RobotFileError(f"{urdf_source}: <robot name>", None, f"{problem}; give --name NAME, "
                             "or name in a robot TOML's [robot]")
    return name


def _read_bytes(path: str) -> tuple[str, bytes]:
    from ftc_input import read_toml  # noqa: F401  (same error style as the TOML reader)

    from .robot_description import RobotFileError

    try:
        data = Path(path).read_bytes()
        return data.decode("utf-8"), data
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotFileError(path, None, f"cannot read: {exc}") from None


def load_urdf(path: str | os.PathLike, tip: str, base: str | None = None, name: str | None = None):
    """A RobotDescription straight from a URDF file, with the defaults above."""
    from .robot_description import RobotFileError, robot_name_problem

    source = os.fspath(path)
    text, data = _read_bytes(source)
    problem = None if name is None else robot_name_problem(name)
    if problem:
        raise RobotFileError("--name", None, problem)
    digest = hashlib.sha256(data + f"\0{tip}\0{base}\0{name}".encode()).hexdigest()
    return describe(text, source, tip, base, name, (0.0, 0.0, -9.81), [], source, digest)


def from_toml(doc: dict, source: str, toml_sha256: str):
    """A robot TOML whose [robot] has `urdf = ...`, with optional [[joints]] overrides."""
    from ftc_input import Table

    from . import robot_description as rd

    top = Table(doc, f"{source}: top level", ("robot", "joints"), rd.RobotFileError)
    robot = top.table("robot", ("name", "urdf", "tip", "base", "gravity"), where=f"{source}: [robot]")
    name = rd._identifier(robot, "name", rd.robot_name_problem) if robot.has("name") else None
    gravity = robot.numbers("gravity", (0.0, 0.0, -9.81), size=3, low=-rd.GRAVITY_MAX, high=rd.GRAVITY_MAX)
    urdf_path = Path(source).parent / robot.text("urdf")
    tip, base = robot.text("tip"), robot.text("base", None)
    text, data = _read_bytes(str(urdf_path))
    digest = hashlib.sha256(toml_sha256.encode() + data).hexdigest()
    return describe(text, str(urdf_path), tip, base, name, gravity, top.tables("joints", []), source, digest)
