"""URDF -> chain description (codegen.chain), read with xml.etree (no ROS needed).

The chain is the joints from `base` (default: the URDF's root link) to `tip`.
  - Revolute and continuous joints about any axis move; fixed joints are merged.
  - Joints off the chain are locked at 0: the links hanging from a chain link (a hand, its
    fingers) are merged into that link's inertial data, as rigidly attached at their
    zero pose.
  - Origins with any xyz and rpy, rpy angles within chain.SNAP of a multiple of pi/2 exact.
  - <inertial> with its own origin and rpy, moved into the link frame.
  - <limit lower upper velocity effort> and <dynamics damping friction> are returned per
    joint, for robot_description to turn into limits and a default LuGre model.
Prismatic, planar and floating joints on the chain are refused.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

from .chain import Chain, ChainJoint, Inertial, identity, inertia_matrix, mat_mul, mat_vec, rpy, unit_vector, vec_add
from .trigpoly import exact

MOVING = ("revolute", "continuous")


class UrdfError(ValueError):
    """The URDF is unreadable or describes something this tool cannot model; one line."""


@dataclass(frozen=True)
class UrdfJoint:
    """What a chain joint's URDF element says besides kinematics (None: not given)."""

    name: str
    kind: str
    lower: float | None
    upper: float | None
    velocity: float | None
    effort: float | None
    damping: float
    friction: float


@dataclass(frozen=True)
class UrdfArm:
    name: str
    chain: Chain
    joints: tuple[UrdfJoint, ...]
    base: str
    tip: str


def _floats(text: str | None, count: int, default: tuple, where: str) -> tuple[float, ...]:
    if text is None:
        return default
    try:
        values = tuple(float(x) for x in text.split())
    except ValueError:
        raise UrdfError(f"{where}: expected {count} numbers, got {text!r}") from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise UrdfError(f"{where}: expected {count} finite numbers, got {text!r}")
    return values


def _attr(element, key: str, where: str, default: float | None = None) -> float | None:
    text = None if element is None else element.get(key)
    if text is None:
        return default
    return _floats(text, 1, (), f"{where} {key}")[0]


def _nonnegative(element, key: str, where: str) -> float:
    """An attribute that must be >= 0 (0 where absent)."""
    value = _attr(element, key, where, 0.0)
    if value < 0:
        raise UrdfError(f"{where} {key}: must be >= 0, got {value!r}")
    return value


def _origin(element, where: str):
    """(rotation, translation) of an <origin> child, exact; lengths bounded as a robot TOML's."""
    from .robot_description import LENGTH_MAX

    origin = element.find("origin")
    xyz = _floats(origin.get("xyz") if origin is not None else None, 3, (0.0, 0.0, 0.0), f"{where} origin xyz")
    if any(abs(x) > LENGTH_MAX for x in xyz):
        raise UrdfError(f"{where} origin xyz: each coordinate must be within +-{LENGTH_MAX:g} m (the bound on "
                        f"a robot TOML's lengths), got {origin.get('xyz')!r}")
    angles = _floats(origin.get("rpy") if origin is not None else None, 3, (0.0, 0.0, 0.0), f"{where} origin rpy")
    return rpy(*angles), tuple(exact(x) for x in xyz)


def _link_inertial(link, where: str) -> Inertial:
    from .robot_description import physical_inertia

    inertial = link.find("inertial")
    if inertial is None:
        return Inertial.zero()
    mass_element = inertial.find("mass")
    if mass_element is not None and mass_element.get("value") is None:
        raise UrdfError(f"{where}: inertial mass: no value attribute")
    mass = _attr(mass_element, "value", f"{where} inertial mass", 0.0)
    if mass < 0:
        raise UrdfError(f"{where}: inertial mass must be >= 0, got {mass!r}")
    element = inertial.find("inertia")
    keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    values = tuple(_attr(element, k, f"{where} inertia", 0.0) for k in keys)
    problem = physical_inertia(values)
    if problem:
        raise UrdfError(f"{where}: inertia {problem}")
    if mass == 0 and any(values):
        raise UrdfError(f"{where}: inertia must be 0 for a massless link (inertial mass 0)")
    rotation, translation = _origin(inertial, f"{where} inertial")
    body = Inertial(exact(mass), (exact(0), exact(0), exact(0)), inertia_matrix(*values))
    return body.moved(rotation, translation)


def _unit_axis(joint, where: str):
    axis = _floats(joint.find("axis").get("xyz") if joint.find("axis") is not None else None,
                   3, (1.0, 0.0, 0.0), f"{where} axis xyz")
    if not any(axis):
        raise UrdfError(f"{where}: axis xyz must not be zero")
    return unit_vector(axis)


def _compose(outer, inner):
    """Transform `inner` given in the frame that `outer` places."""
    (r1, t1), (r2, t2) = outer, inner
    return mat_mul(r1, r2), vec_add(t1, mat_vec(r1, t2))


def _unique(elements, kind: str, where: str) -> dict:
    """The <link> or <joint> elements by name; a name given twice is an error."""
    out = {}
    for element in elements:
        name = element.get("name")
        if name in out:
            raise UrdfError(f"{where}: {kind} {name!r}: given twice ({kind} names must be unique)")
        out[name] = element
    return out


def _check_tree(by_child: dict, where: str) -> None:
    """Every link's parents lead up to a root: the URDF is a tree, with no closed loop."""
    for start in by_child:
        seen, link = [], start
        while link in by_child:
            if link in seen:
                loop = ", ".join(map(repr, seen[seen.index(link):]))
                raise UrdfError(f"{where}: links {loop} form a closed loop: a URDF must be a tree "
                                "(closed chains are not supported)")
            seen.append(link)
            link = by_child[link].find("parent").get("link")


def parse_urdf(text: str, source: str, tip: str, base: str | None = None) -> UrdfArm:
    where = source
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UrdfError(f"{where}: not valid XML: {exc}") from None
    if root.tag != "robot":
        raise UrdfError(f"{where}: root element must be <robot>, got <{root.tag}>")
    links = _unique(root.findall("link"), "link", where)
    by_child, children = {}, {}
    for name, joint in _unique(root.findall("joint"), "joint", where).items():
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise UrdfError(f"{where}: joint {name!r}: needs <parent link> and <child link>")
        for role, element in (("parent", parent), ("child", child)):
            if element.get("link") not in links:
                raise UrdfError(f"{where}: joint {name!r}: {role} link {element.get('link')!r} not found")
        if child.get("link") in by_child:
            raise UrdfError(f"{where}: link {child.get('link')!r}: child of two joints "
                            f"({by_child[child.get('link')].get('name')!r}, {name!r}): a URDF must be a tree "
                            "(closed chains are not supported)")
        by_child[child.get("link")] = joint
        children.setdefault(parent.get("link"), []).append(joint)
    _check_tree(by_child, where)
    if tip not in links:
        raise UrdfError(f"{where}: tip link {tip!r} not found (links: {', '.join(sorted(links))})")
    roots = [name for name in links if name not in by_child]
    if base is None:
        if len(roots) != 1:
            raise UrdfError(f"{where}: {len(roots)} root links ({', '.join(roots)}): name the base link")
        base = roots[0]
    elif base not in links:
        raise UrdfError(f"{where}: base link {base!r} not found")

    path = []                                   # joints from base to tip
    link = tip
    while link != base:
        if link not in by_child:
            raise UrdfError(f"{where}: tip link {tip!r} does not hang from base link {base!r}")
        path.append(by_child[link])
        link = by_child[link].find("parent").get("link")
    path.reverse()
    on_path = {base} | {j.find("child").get("link") for j in path}

    def subtree(link_name: str) -> Inertial:
        """A link and everything hanging from it (joints at 0), in its own frame."""
        body = _link_inertial(links[link_name], f"{where}: link {link_name!r}")
        for joint in children.get(link_name, []):
            child = joint.find("child").get("link")
            if child in on_path:
                continue
            placement = _origin(joint, f"{where}: joint {joint.get('name')!r}")
            body = body + subtree(child).moved(*placement)
        return body

    chain_joints, extras = [], []
    placement = (identity(), (exact(0), exact(0), exact(0)))   # of the next joint, in the body frame
    body = None                                                 # None: still on the fixed base
    for joint in path:
        name, kind = joint.get("name"), joint.get("type")
        jwhere = f"{where}: joint {name!r}"
        child = joint.find("child").get("link")
        placement = _compose(placement, _origin(joint, jwhere))
        if kind == "fixed":
            if body is not None:
                body = body + subtree(child).moved(*placement)
            continue
        if kind not in MOVING:
            raise UrdfError(f"{jwhere}: type {kind!r} is not supported (only revolute, continuous "
                            "and fixed joints on the chain)")
        if joint.find("mimic") is not None:
            raise UrdfError(f"{jwhere}: <mimic joint={joint.find('mimic').get('joint')!r}> is not supported on "
                            "the chain (each chain joint moves on its own)")
        if body is not None:
            chain_joints[-1] = (*chain_joints[-1][:4], body)
        limit, dynamics = joint.find("limit"), joint.find("dynamics")
        extras.append(UrdfJoint(
            name=name, kind=kind,
            lower=_attr(limit, "lower", jwhere + " limit") if kind == "revolute" else None,
            upper=_attr(limit, "upper", jwhere + " limit") if kind == "revolute" else None,
            velocity=_attr(limit, "velocity", jwhere + " limit"),
            effort=_attr(limit, "effort", jwhere + " limit"),
            damping=_nonnegative(dynamics, "damping", jwhere + " dynamics"),
            friction=_nonnegative(dynamics, "friction", jwhere + " dynamics")))
        chain_joints.append((name, *placement, _unit_axis(joint, jwhere), None))
        placement = (identity(), (exact(0), exact(0), exact(0)))
        body = subtree(child)
    if not chain_joints:
        raise UrdfError(f"{where}: no revolute or continuous joint between {base!r} and {tip!r}")
    chain_joints[-1] = (*chain_joints[-1][:4], body)
    chain = Chain(tuple(ChainJoint(n, r, t, a, b) for n, r, t, a, b in chain_joints))
    return UrdfArm(root.get("name") or "robot", chain, tuple(extras), base, tip)
