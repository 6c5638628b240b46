"""The peers of bench/run.py, built from the same robot file and measured in the same run.

Pinocchio (`pin` from PyPI) and Corke's Robotics Toolbox (`roboticstoolbox-python`) get the
arm from its standard-DH table as toolchain_notes.md says: joint i+1 placed at
Tz(d_i) Tx(a_i) Rx(alpha_i) in joint i's frame (the home offset as Rz(theta_offset) in the
joint's placement), link i's inertia (about its COM, in DH frame i) attached to joint i with
that same placement, the armature in `model.armature` (the Toolbox: motor inertia Jm with
gear ratio 1).  Friction is not modelled by either, so they are compared with our
frictionless forward dynamics; `check` gives the largest differences.
"""
from __future__ import annotations

import numpy as np


def dh_rows(desc) -> list[dict]:
    """Per joint: a, alpha, d, offset (rad), mass, com, inertia (3x3 about the COM), armature."""
    rows = []
    for j in desc.joints:
        ixx, iyy, izz, ixy, ixz, iyz = j.inertia
        rows.append(dict(a=j.a, alpha=np.radians(j.alpha_deg), d=j.d, offset=np.radians(j.theta_offset_deg),
                         mass=j.mass, com=np.array(j.com), armature=j.armature,
                         inertia=np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])))
    return rows


def arm_file_doubles(desc) -> np.ndarray:
    """bench/pinocchio_driver.cpp's ARM file: [n, gravity], per joint [a, alpha, d, offset, mass,
    com, ixx iyy izz ixy ixz iyz, armature]."""
    values = [desc.n, *desc.gravity]
    for r, j in zip(dh_rows(desc), desc.joints):
        values += [r["a"], r["alpha"], r["d"], r["offset"], r["mass"], *r["com"], *j.inertia, r["armature"]]
    return np.array(values, dtype=float)


class Pinocchio:
    """The arm as a pinocchio.Model, its Data, and the calls the bench times."""

    def __init__(self, desc):
        import pinocchio as pin

        self.pin = pin
        model = pin.Model()
        model.gravity.linear = np.array(desc.gravity, dtype=float)
        parent, placement = 0, pin.SE3.Identity()
        for i, r in enumerate(dh_rows(desc)):
            home = pin.SE3(pin.utils.rotate("z", r["offset"]), np.zeros(3))
            parent = model.addJoint(parent, pin.JointModelRZ(), placement * home, f"joint{i + 1}")
            link = (pin.SE3(np.eye(3), np.array([0, 0, r["d"]])) * pin.SE3(np.eye(3), np.array([r["a"], 0, 0]))
                    * pin.SE3(pin.utils.rotate("x", r["alpha"]), np.zeros(3)))
            model.appendBodyToJoint(parent, pin.Inertia(r["mass"], r["com"], r["inertia"]), link)
            placement = link
        model.armature = np.array([r["armature"] for r in dh_rows(desc)])
        self.model, self.data = model, model.createData()
        self.version = pin.__version__

    def aba(self, q, v, tau):
        return self.pin.aba(self.model, self.data, q, v, tau)

    def crba(self, q):
        return self.pin.crba(self.model, self.data, q)

    def rnea(self, q, v, a):
        return self.pin.rnea(self.model, self.data, q, v, a)

    def gravity(self, q):
        return self.pin.computeGeneralizedGravity(self.model, self.data, q)

    def coriolis(self, q, v):
        return self.pin.computeCoriolisMatrix(self.model, self.data, q, v)

    def mass_matrix(self, q) -> np.ndarray:
        """crba fills the upper triangle only: the full symmetric M."""
        m = np.array(self.crba(q))
        return np.triu(m) + np.triu(m, 1).T


class Toolbox:
    """The arm as a roboticstoolbox DHRobot (its `rne` runs in the Toolbox's C extension)."""

    def __init__(self, desc):
        import roboticstoolbox as rtb

        links = [rtb.RevoluteDH(d=r["d"], a=r["a"], alpha=r["alpha"], offset=r["offset"], m=r["mass"],
                                r=r["com"], I=r["inertia"], Jm=r["armature"], G=1.0, B=0.0, Tc=[0.0, 0.0])
                 for r in dh_rows(desc)]
        self.robot = rtb.DHRobot(links, name=desc.name, gravity=np.array(desc.gravity, dtype=float))
        self.version = rtb.__version__

    def rne(self, q, qd, qdd):
        return self.robot.rne(q, qd, qdd)


def check(robot, pinocchio: Pinocchio | None, toolbox: Toolbox | None, points: int = 20, seed: int = 0) -> dict:
    """Largest |difference| of each peer from ours at random states within the joint limits:
    M (crba), frictionless qdd (aba), inverse dynamics tau = M qdd + C qd + G (rnea, rne)."""
    rng = np.random.default_rng(seed)
    lim = robot.limits
    worst: dict[str, float] = {}

    def note(key, value):
        worst[key] = max(worst.get(key, 0.0), float(np.abs(value).max()))

    for _ in range(points):
        q = rng.uniform(lim.q_min, lim.q_max)
        qd = rng.uniform(-1, 1, robot.n) * lim.qd_max
        tau = rng.uniform(-0.5, 0.5, robot.n) * lim.tau_max
        qdd = robot.forward_dynamics(q, qd, tau, np.zeros(robot.n), 0.0)
        tau_id = robot.mass_matrix(q) @ qdd + robot.coriolis_matrix(q, qd) @ qd + robot.gravity(q)
        if pinocchio is not None:
            note("pin.crba M", pinocchio.mass_matrix(q) - robot.mass_matrix(q))
            note("pin.aba qdd", pinocchio.aba(q, qd, tau) - qdd)
            note("pin.rnea tau", pinocchio.rnea(q, qd, qdd) - tau_id)
        if toolbox is not None:
            note("rtb rne tau", toolbox.rne(q, qd, qdd) - tau_id)
    return worst
