"""A robot description -> URDF text: its chain with inertias, limits and friction, so that
RViz, MuJoCo or Pinocchio can show and check the same arm (`python -m codegen robot.toml
--urdf out.urdf`).

Links are named `base` and `<joint>_link`; each joint's <origin> is its placement, its
<axis> the chain's axis, and each link's <inertial> its centre of mass and inertia about it
in the link frame.  URDF has no armature: it is written as a comment, and a robot TOML
that references the file gives it back ([[joints]] armature).  <limit> carries q_min/q_max/tau_max/qd_max, <dynamics> the LuGre
model's viscous (sigma2) and Coulomb (fc) levels.  Numbers are written with repr (17
significant digits), so loading the file back (codegen.urdf) gives the same dynamics to
rounding, and rotations that were exact (multiples of pi/2) are exact again.
"""
from __future__ import annotations

import math
from xml.sax.saxutils import quoteattr

from .robot_description import RobotDescription



def _dynamics_line(friction) -> str:
    """URDF's <dynamics>: the friction model's viscous and Coulomb levels."""
    damping, coulomb = friction.urdf_dynamics()
    return f'    <dynamics damping="{damping!r}" friction="{coulomb!r}"/>'

def _rpy(r) -> tuple[float, float, float]:
    """Roll, pitch, yaw of a rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r = [[float(x) for x in row] for row in r]
    pitch = math.atan2(-r[2][0], math.hypot(r[0][0], r[1][0]))
    if math.hypot(r[0][0], r[1][0]) < 1e-12:        # gimbal lock: put it all in yaw
        return 0.0, pitch, math.atan2(-r[0][1], r[1][1])
    return math.atan2(r[2][1], r[2][2]), pitch, math.atan2(r[1][0], r[0][0])


def _numbers(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def to_urdf(robot: RobotDescription) -> str:
    lines = ['<?xml version="1.0"?>',
             f"<!-- {robot.name}: written by ftc codegen from {robot.source} "
             f"(sha256 {robot.sha256}); gravity {list(robot.gravity)} in the base frame -->",
             f"<robot name={quoteattr(robot.name)}>", '  <link name="base"/>']
    parent = "base"
    for joint, chain_joint in zip(robot.joints, robot.chain.joints):
        link = f"{joint.name}_link"
        body = chain_joint.link
        i = body.inertia
        lines += [
            f"  <link name={quoteattr(link)}>",
            "    <inertial>",
            f'      <origin xyz="{_numbers(body.com)}" rpy="0 0 0"/>',
            f'      <mass value="{float(body.mass)!r}"/>',
            f'      <inertia ixx="{float(i[0][0])!r}" iyy="{float(i[1][1])!r}" izz="{float(i[2][2])!r}" '
            f'ixy="{float(i[0][1])!r}" ixz="{float(i[0][2])!r}" iyz="{float(i[1][2])!r}"/>',
            "    </inertial>",
            "  </link>",
            f'  <joint name={quoteattr(joint.name)} type="revolute">',
            f"    <parent link={quoteattr(parent)}/>",
            f"    <child link={quoteattr(link)}/>",
            f'    <origin xyz="{_numbers(chain_joint.translation)}" rpy="{_numbers(_rpy(chain_joint.rotation))}"/>',
            f'    <axis xyz="{_numbers(chain_joint.axis)}"/>',
            f'    <limit lower="{joint.q_min!r}" upper="{joint.q_max!r}" effort="{joint.tau_max!r}" '
            f'velocity="{joint.qd_max!r}"/>',
            _dynamics_line(joint.friction),
            f"    <!-- armature {joint.armature!r} kg m^2 (URDF has no field for it) -->",
            "  </joint>",
        ]
        parent = link
    lines += ["</robot>", ""]
    return "\n".join(lines)
