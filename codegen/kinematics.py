"""Forward kinematics from standard DH parameters, as exact trig polynomials.

Frame i sits at the distal end of link i: ^{i-1}A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i),
theta_i = q_i + theta_offset_i.  Joint i turns about z_{i-1} through p_{i-1}.
"""
from __future__ import annotations

from dataclasses import dataclass

from .robot_description import RobotDescription
from .trigpoly import TrigRing, exact, exact_cos_sin

Vec = list  # 3 PolyElements
Mat = list  # 3 rows of 3 PolyElements


def matmul(a: Mat, b: Mat) -> Mat:
    return [[sum((a[i][k] * b[k][j] for k in range(3)), a[0][0].ring.zero) for j in range(3)]
            for i in range(3)]


def matvec(a: Mat, v: Vec) -> Vec:
    return [sum((a[i][k] * v[k] for k in range(3)), v[0].ring.zero) for i in range(3)]


def cross(a: Vec, b: Vec) -> Vec:
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


@dataclass
class Kinematics:
    """Pose of every link frame and centre of mass in the base frame."""

    trig: TrigRing
    rotations: list[Mat]   # R_0i, i = 0..n (R_00 = identity)
    origins: list[Vec]     # p_0i, i = 0..n
    coms: list[Vec]        # centre of mass of link i (1..n) in the base frame, index i-1

    def axis(self, j: int) -> Vec:
        """z axis of frame j: the axis of joint j+1."""
        return [self.rotations[j][r][2] for r in range(3)]


def forward_kinematics(robot: RobotDescription, trig: TrigRing | None = None) -> Kinematics:
    trig = trig or TrigRing(robot.n)
    one, zero = trig.ring.one, trig.ring.zero
    rot = [[one if i == j else zero for j in range(3)] for i in range(3)]
    org = [zero, zero, zero]
    rotations, origins, coms = [rot], [org], []
    for i, joint in enumerate(robot.joints):
        co, so = exact_cos_sin(joint.theta_offset_deg)
        ct = trig.c[i] * trig.const(co) - trig.s[i] * trig.const(so)   # cos(q + offset)
        st = trig.s[i] * trig.const(co) + trig.c[i] * trig.const(so)   # sin(q + offset)
        ca, sa = (trig.const(x) for x in exact_cos_sin(joint.alpha_deg))
        local = [[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [zero, sa, ca]]
        offset = [ct * trig.const(exact(joint.a)), st * trig.const(exact(joint.a)),
                  trig.const(exact(joint.d))]
        org = [trig.reduce(o + t) for o, t in zip(org, matvec(rot, offset))]
        rot = [[trig.reduce(x) for x in row] for row in matmul(rot, local)]
        com = [trig.const(exact(x)) for x in joint.com]
        coms.append([trig.reduce(o + t) for o, t in zip(org, matvec(rot, com))])
        rotations.append(rot)
        origins.append(org)
    return Kinematics(trig, rotations, origins, coms)
