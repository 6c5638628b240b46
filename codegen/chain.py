"""The one internal description of a serial revolute chain, in exact rational numbers.

Each joint i has
  - a fixed placement (R_i, t_i): the joint frame in its parent link's frame,
  - a unit axis a_i in the joint frame; the link frame is the joint frame turned by q_i
    about a_i, so ^{parent}T_{link} = (R_i, t_i) Rot(a_i, q_i),
  - the inertial data of the link it drives, in that link frame: mass, centre of mass,
    inertia about the centre of mass.
Every number is a SymPy Rational: the decimal the user wrote, and rotation entries that are
exactly 0 and +-1 where an angle lies within SNAP of a multiple of pi/2, so the exact trig
algebra downstream keeps its zeros.  Two loaders produce it: `dh_chain` here (standard DH
tables) and codegen.urdf (URDF files).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import sympy as sp

from .trigpoly import exact

SNAP = 1e-9  # rad: angles this close to a multiple of pi/2 are taken as exactly that

Rat = sp.Rational
Vec3 = tuple[Rat, Rat, Rat]
Mat3 = tuple[Vec3, Vec3, Vec3]


def cos_sin(angle: float) -> tuple[Rat, Rat]:
    """Rational cos and sin of an angle in rad with c^2 + s^2 = 1 exactly, so that rotations
    are exactly orthogonal: exactly 0/+-1 within SNAP of a multiple of pi/2; otherwise the
    nearest quarter turn k pi/2 turned on by d = angle - k pi/2 (|d| <= pi/4), whose cos and
    sin come from the half-angle tangent t: (1 - t^2)/(1 + t^2), 2t/(1 + t^2), within an ulp."""
    k = round(angle / (math.pi / 2))
    ck, sk = [(1, 0), (0, 1), (-1, 0), (0, -1)][k % 4]
    d = angle - k * math.pi / 2
    if abs(d) <= SNAP:
        return Rat(ck), Rat(sk)
    t = exact(math.tan(d / 2))
    cd, sd = (1 - t * t) / (1 + t * t), 2 * t / (1 + t * t)
    return ck * cd - sk * sd, sk * cd + ck * sd


def unit_vector(v) -> Vec3:
    """A rational vector of norm exactly 1 along the float vector v (within an ulp): exact
    where v is a signed unit axis, else through the stereographic projection."""
    norm = math.sqrt(sum(x * x for x in v))
    u = [x / norm for x in v]
    for k in range(3):
        if abs(abs(u[k]) - 1) <= SNAP:
            return tuple(Rat(int(math.copysign(1, u[k])) if i == k else 0) for i in range(3))
    sign = 1 if u[2] >= 0 else -1                 # project from the pole opposite to v
    a, b = exact(u[0] / (1 + sign * u[2])), exact(u[1] / (1 + sign * u[2]))
    d = 1 + a * a + b * b
    return (2 * a / d, 2 * b / d, sign * (1 - a * a - b * b) / d)


def identity() -> Mat3:
    one, zero = Rat(1), Rat(0)
    return ((one, zero, zero), (zero, one, zero), (zero, zero, one))


def mat_mul(a: Mat3, b: Mat3) -> Mat3:
    return tuple(tuple(sum((a[i][k] * b[k][j] for k in range(3)), Rat(0)) for j in range(3))
                 for i in range(3))


def mat_vec(a: Mat3, v: Vec3) -> Vec3:
    return tuple(sum((a[i][k] * v[k] for k in range(3)), Rat(0)) for i in range(3))


def transpose(a: Mat3) -> Mat3:
    return tuple(tuple(a[j][i] for j in range(3)) for i in range(3))


def vec_add(a: Vec3, b: Vec3) -> Vec3:
    return tuple(x + y for x, y in zip(a, b))


def rot_x(angle: float) -> Mat3:
    c, s = cos_sin(angle)
    return ((Rat(1), Rat(0), Rat(0)), (Rat(0), c, -s), (Rat(0), s, c))


def rot_y(angle: float) -> Mat3:
    c, s = cos_sin(angle)
    return ((c, Rat(0), s), (Rat(0), Rat(1), Rat(0)), (-s, Rat(0), c))


def rot_z(angle: float) -> Mat3:
    c, s = cos_sin(angle)
    return ((c, -s, Rat(0)), (s, c, Rat(0)), (Rat(0), Rat(0), Rat(1)))


def rpy(roll: float, pitch: float, yaw: float) -> Mat3:
    """URDF's fixed-axis roll-pitch-yaw: Rz(yaw) Ry(pitch) Rx(roll)."""
    return mat_mul(rot_z(yaw), mat_mul(rot_y(pitch), rot_x(roll)))


@dataclass(frozen=True)
class Inertial:
    """A rigid body: mass, centre of mass and inertia about it, in a given frame."""

    mass: Rat
    com: Vec3
    inertia: Mat3          # symmetric, about the centre of mass

    @staticmethod
    def zero() -> "Inertial":
        z = Rat(0)
        return Inertial(z, (z, z, z), ((z, z, z), (z, z, z), (z, z, z)))

    def moved(self, rotation: Mat3, translation: Vec3) -> "Inertial":
        """The same body seen from a frame in which this one sits at (rotation, translation)."""
        inertia = mat_mul(rotation, mat_mul(self.inertia, transpose(rotation)))
        return Inertial(self.mass, vec_add(translation, mat_vec(rotation, self.com)), inertia)

    def __add__(self, other: "Inertial") -> "Inertial":
        """Two bodies rigidly joined (same frame): parallel-axis theorem about the joint COM."""
        mass = self.mass + other.mass
        if mass == 0:
            return Inertial.zero()
        com = tuple((self.mass * a + other.mass * b) / mass for a, b in zip(self.com, other.com))
        inertia = [[self.inertia[i][j] + other.inertia[i][j] for j in range(3)] for i in range(3)]
        for body in (self, other):
            d = [x - c for x, c in zip(body.com, com)]
            dd = sum(x * x for x in d)
            for i in range(3):
                for j in range(3):
                    inertia[i][j] += body.mass * ((dd if i == j else 0) - d[i] * d[j])
        return Inertial(mass, com, tuple(tuple(row) for row in inertia))


@dataclass(frozen=True)
class ChainJoint:
    """One revolute joint: placement in the parent link frame, axis, and the link it drives."""

    name: str
    rotation: Mat3         # joint frame axes in the parent link frame
    translation: Vec3      # joint frame origin in the parent link frame
    axis: Vec3             # unit vector in the joint frame
    link: Inertial         # in the link frame


@dataclass(frozen=True)
class Chain:
    joints: tuple[ChainJoint, ...]

    @property
    def n(self) -> int:
        return len(self.joints)


def inertia_matrix(ixx, iyy, izz, ixy, ixz, iyz) -> Mat3:
    """[ixx, iyy, izz, ixy, ixz, iyz] as exact decimals in a symmetric tensor."""
    xx, yy, zz, xy, xz, yz = (exact(x) for x in (ixx, iyy, izz, ixy, ixz, iyz))
    return ((xx, xy, xz), (xy, yy, yz), (xz, yz, zz))


def dh_chain(joints) -> Chain:
    """Standard DH (frame i at the distal end of link i, ^{i-1}A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha),
    theta = q + theta_offset) as a chain.

    Joint i turns about z_{i-1}: its joint frame is DH frame i-1 turned by theta_offset_i, and
    its link frame is that frame turned by q_i, so the fixed Tz(d_i) Tx(a_i) Rx(alpha_i) of
    link i becomes part of joint i+1's placement, and link i's inertial data (given in DH
    frame i) is moved into its link frame by the same transform."""
    out = []
    previous = (identity(), (Rat(0), Rat(0), Rat(0)))     # Tz(d) Tx(a) Rx(alpha) of the last link
    for j in joints:
        rot_prev, t_prev = previous
        rotation = mat_mul(rot_prev, rot_z(math.radians(j.theta_offset_deg)))
        link_rot = rot_x(math.radians(j.alpha_deg))
        link_t = (exact(j.a), Rat(0), exact(j.d))
        body = Inertial(exact(j.mass), tuple(exact(x) for x in j.com), inertia_matrix(*j.inertia))
        out.append(ChainJoint(j.name, rotation, t_prev, (Rat(0), Rat(0), Rat(1)),
                              body.moved(link_rot, link_t)))
        previous = (link_rot, link_t)
    return Chain(tuple(out))


def axis_inertias(chain: Chain, angles) -> list[Rat]:
    """Each joint's rigid-body M_ii at the joint angles `angles` (rad), exactly: the inertia
    about its axis of the links it moves, sum over k >= i of a_i . I_k a_i + m_k |a_i x (c_k - o_i)|^2
    in the base frame (a_i its axis, o_i its origin, c_k and I_k link k's centre of mass and
    inertia).  Each term is >= 0, so M_ii is 0 exactly when the joint moves nothing."""
    rot, org, axes, origins, bodies = identity(), (Rat(0), Rat(0), Rat(0)), [], [], []
    for joint, angle in zip(chain.joints, angles):
        org = vec_add(org, mat_vec(rot, joint.translation))
        rot = mat_mul(rot, joint.rotation)
        a = joint.axis
        c, s = cos_sin(angle)
        turn = tuple(tuple((c if r == k else 0) + s * skew + (1 - c) * a[r] * a[k]
                           for k, skew in enumerate(row))
                     for r, row in enumerate(((0, -a[2], a[1]), (a[2], 0, -a[0]), (-a[1], a[0], 0))))
        axes.append(mat_vec(rot, a))
        origins.append(org)
        rot = mat_mul(rot, turn)
        bodies.append(joint.link.moved(rot, org))
    out = []
    for i, (a, o) in enumerate(zip(axes, origins)):
        total = Rat(0)
        for body in bodies[i:]:
            r = [x - y for x, y in zip(body.com, o)]
            arm = (a[1] * r[2] - a[2] * r[1], a[2] * r[0] - a[0] * r[2], a[0] * r[1] - a[1] * r[0])
            total += sum(a[p] * body.inertia[p][q] * a[q] for p in range(3) for q in range(3))
            total += body.mass * sum(x * x for x in arm)
        out.append(total)
    return out
