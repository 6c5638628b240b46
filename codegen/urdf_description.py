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
    """A URDF name as a lowercase C identifier (the names downstream code sees)."""
    out = re.sub(r"[^a-z0-9_]", "_", name.lower())
    return out if re.match(r"[a-z]", out) else "j_" + out


def _default_friction(damping: float, friction: float) -> dict:
    fc = max(friction, MIN_COULOMB)
    return {"sigma0": fc / PRESLIDING, "sigma1": 0.0, "sigma2": max(damping, 0.0), "fc": fc, "fs": fc,
            "vs": STRIBECK_VELOCITY, "stribeck_exponent": 2.0}


def describe(urdf_text: str, urdf_source: str, tip: str, base: str | None, name: str | None,
             gravity, overrides: list[dict], source: str, sha256: str):
    """The RobotDescription of a URDF chain with per-joint `overrides` (raw TOML tables)."""
    from . import robot_description as rd

    try:
        arm = parse_urdf(urdf_text, urdf_source, tip, base)
    except UrdfError as exc:
        raise rd.RobotFileError(str(exc)) from None
    by_name = {j.name: j for j in arm.joints}
    given = {}
    for index, raw in enumerate(overrides):
        where = f"{source}: joints[{index}]"
        if not isinstance(raw, dict) or raw.get("name") not in by_name:
            raise rd.RobotFileError(f"{where}: field 'name': must name a chain joint of the URDF "
                                    f"({', '.join(by_name)}), got {raw.get('name')!r}"
                                    if isinstance(raw, dict) else f"{where}: must be a table")
        for key in raw:
            if key not in ("name",) + JOINT_OVERRIDES:
                raise rd.RobotFileError(f"{where} ({raw['name']}): unknown key {key!r} "
                                        f"(allowed: name, {', '.join(JOINT_OVERRIDES)})")
        if raw["name"] in given:
            raise rd.RobotFileError(f"{where} ({raw['name']}): field 'name': given twice")
        given[raw["name"]] = raw
    joints = []
    for j in arm.joints:
        raw = dict(given.get(j.name, {}))
        raw.pop("name", None)
        where = f"{source}: joint {j.name}"
        fields = {"armature": 0.0,
                  "q_min": -CONTINUOUS_RANGE if j.lower is None else j.lower,
                  "q_max": CONTINUOUS_RANGE if j.upper is None else j.upper,
                  "qd_max": j.velocity, "tau_max": j.effort,
                  "friction": _default_friction(j.damping, j.friction)}
        fields.update(raw)
        for key, urdf_attr in (("qd_max", "velocity"), ("tau_max", "effort")):
            if fields[key] is None or (key not in raw and fields[key] <= 0):
                raise rd.RobotFileError(f"{where}: field {key!r}: the URDF gives no <limit {urdf_attr}>; "
                                        f"give {key} in a [[joints]] table of a robot TOML")
        spec = tuple(f for f in rd._JOINT_FIELDS if f[0] in JOINT_OVERRIDES)
        values = rd._read_table(fields, spec, where)
        joints.append(rd.finish_joint(identifier(j.name), values, where))
    names = [j.name for j in joints]
    if len(set(names)) != len(names):
        raise rd.RobotFileError(f"{source}: joint names clash once made C identifiers: {', '.join(names)}")
    robot_name = name or identifier(arm.name)
    chain = arm.chain
    chain = type(chain)(tuple(type(c)(identifier(c.name), c.rotation, c.translation, c.axis, c.link)
                              for c in chain.joints))
    return rd.RobotDescription(name=robot_name, gravity=tuple(gravity), joints=tuple(joints),
                               source=source, sha256=sha256, loaded_chain=chain)


def _read_text(path: str) -> tuple[str, bytes]:
    from .robot_description import RobotFileError

    try:
        data = Path(path).read_bytes()
        return data.decode("utf-8"), data
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotFileError(f"{path}: cannot read: {exc}") from None


def load_urdf(path: str | os.PathLike, tip: str, base: str | None = None, name: str | None = None):
    """A RobotDescription straight from a URDF file, with the defaults above."""
    from .robot_description import _identifier, _Invalid, RobotFileError

    source = os.fspath(path)
    text, data = _read_text(source)
    if name is not None:
        try:
            _identifier(name)
        except _Invalid as exc:
            raise RobotFileError(f"--name: {exc}") from None
    digest = hashlib.sha256(data + f"\0{tip}\0{base}\0{name}".encode()).hexdigest()
    return describe(text, source, tip, base, name, (0.0, 0.0, -9.81), [], source, digest)


def from_toml(robot: dict, joints: list, source: str, toml_sha256: str):
    """The [robot] table with `urdf = ...` and the optional [[joints]] overrides."""
    from . import robot_description as rd

    where = f"{source}: [robot]"
    allowed = ("name", "urdf", "tip", "base", "gravity")
    for key in robot:
        if key not in allowed:
            raise rd.RobotFileError(f"{where}: unknown key {key!r} (allowed: {', '.join(allowed)})")
    for key in ("urdf", "tip"):
        if not isinstance(robot.get(key), str):
            raise rd.RobotFileError(f"{where}: field {key!r}: must be a string, got {robot.get(key)!r}")
    if "base" in robot and not isinstance(robot["base"], str):
        raise rd.RobotFileError(f"{where}: field 'base': must be a string, got {robot['base']!r}")
    try:
        name = rd._identifier(robot["name"]) if "name" in robot else None
        gravity = rd._vector(3)(robot["gravity"]) if "gravity" in robot else (0.0, 0.0, -9.81)
    except rd._Invalid as exc:
        raise rd.RobotFileError(f"{where}: {exc}") from None
    urdf_path = Path(source).parent / robot["urdf"]
    text, data = _read_text(str(urdf_path))
    digest = hashlib.sha256(toml_sha256.encode() + data).hexdigest()
    return describe(text, str(urdf_path), robot["tip"], robot.get("base"), name, gravity, joints,
                    source, digest)
