"""Forward kinematics of a chain description (codegen.chain), as exact trig polynomials.

Link i's frame in its parent's: (R_i, t_i) Rot(a_i, q_i), with
Rot(a, q) = cos q 1 + sin q [a]x + (1 - cos q) a a^T (Rodrigues).  Joint i turns about
a_i through the origin of link i's frame.
"""
from __future__ import annotations

from dataclasses import dataclass

from .chain import Chain
from .trigpoly import TrigRing

Vec = list  # 3 PolyElements
Mat = list  # 3 rows of 3 PolyElements


def matmul(a: Mat, b: Mat) -> Mat:
    return [[sum((a[i][k] * b[k][j] for k in range(3)), a[0][0].ring.zero) for j in range(3)]
            for i in range(3)]


def matvec(a: Mat, v: Vec) -> Vec:
    return [sum((a[i][k] * v[k] for k in range(3)), v[0].ring.zero) for i in range(3)]


def cross(a: Vec, b: Vec) -> Vec:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def axis_rotation(trig: TrigRing, i: int, axis) -> Mat:
    """Rot(axis, q_i) as polynomials in s_i, c_i (exact zeros where the axis has them)."""
    s, c, one = trig.s[i], trig.c[i], trig.ring.one
    a = [trig.const(x) for x in axis]
    skew = [[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]
    return [[(c if r == k else 0) + s * skew[r][k] + (one - c) * a[r] * a[k] for k in range(3)]
            for r in range(3)]


@dataclass
class Kinematics:
    """Pose of every link frame, joint axis and centre of mass in the base frame."""

    trig: TrigRing
    rotations: list[Mat]   # R_0i of link i's frame, i = 0..n-1
    origins: list[Vec]     # its origin, on the axis of joint i
    axes: list[Vec]        # axis of joint i in the base frame
    coms: list[Vec]        # centre of mass of link i in the base frame


def forward_kinematics(chain: Chain, trig: TrigRing | None = None) -> Kinematics:
    trig = trig or TrigRing(chain.n)
    one, zero = trig.ring.one, trig.ring.zero
    rot = [[one if i == j else zero for j in range(3)] for i in range(3)]
    org = [zero, zero, zero]
    kin = Kinematics(trig, [], [], [], [])
    for i, joint in enumerate(chain.joints):
        placement = [[trig.const(x) for x in row] for row in joint.rotation]
        org = [trig.reduce(o + t) for o, t in zip(org, matvec(rot, [trig.const(x) for x in joint.translation]))]
        joint_rot = matmul(rot, placement)
        kin.axes.append([trig.reduce(x) for x in matvec(joint_rot, [trig.const(x) for x in joint.axis])])
        rot = [[trig.reduce(x) for x in row] for row in matmul(joint_rot, axis_rotation(trig, i, joint.axis))]
        com = [trig.const(x) for x in joint.link.com]
        kin.coms.append([trig.reduce(o + t) for o, t in zip(org, matvec(rot, com))])
        kin.rotations.append(rot)
        kin.origins.append(org)
    return kin
