"""The plant with model error: <robot>_uncertain_plant_step(x, tau, dt, friction, scale).

The same period as plant_step (plant.py), on a plant whose parameters differ from the model's
by per-link factors scale = [mass_1..n, inertia_1..n, friction_1..n]:
  - M, C and G are linear in each link's mass and in its inertia tensor, so
        M(q; a, b) = M(q) + sum_i (a_i - 1) dM^mass_i(q) + (b_i - 1) dM^inertia_i(q)
    with dM^mass_i = m_i Jv_i^T Jv_i (the COM held where the robot file puts it) and
    dM^inertia_i = Jw_i^T I_i Jw_i, each found exactly as the difference of two Lagrangian
    models, one with link i's mass (inertia) doubled; the Christoffel symbols and
    G = dP/dq follow from M and P the same way (G depends on the masses only);
  - scaling sigma0, sigma1, sigma2, Fc and Fs of a joint by k leaves the bristle state's
    equation unchanged and multiplies its friction torque by k, so the friction factor
    scales the LuGre torque.
Only the simulation loops use it (the firmware's model is the controller's, not this one);
scale = 1 gives plant_step's numbers.
"""
from __future__ import annotations

import dataclasses

import sympy as sp

from .lagrange import LagrangeModel, derive_lagrange
from .plant import period, plant_inputs
from .program import Program


def supported(model) -> bool:
    """Per-link factors need each link's part of M, C and G (the Lagrangian formulation) and
    the link's mass and inertia as fields of the robot description (a DH table; a URDF robot's
    inertials live in its chain description)."""
    return isinstance(model, LagrangeModel) and all(
        hasattr(j, "mass") and hasattr(j, "inertia") for j in model.robot.joints)


def _with_link(robot, i: int, **changes):
    joints = list(robot.joints)
    joints[i] = dataclasses.replace(joints[i], **changes)
    return dataclasses.replace(robot, joints=tuple(joints) if isinstance(robot.joints, tuple) else joints)


class ScaledModel:
    """The LagrangeModel methods the plant step uses, for the plant with per-link factors
    (mass_scale, inertia_scale: columns of input symbols)."""

    def __init__(self, model: LagrangeModel, mass_scale, inertia_scale):
        self.model, self.robot, self.kin = model, model.robot, model.kin
        n = self.robot.n
        self.terms = []            # (factor - 1, the link's part as a LagrangeModel-sized difference)
        for i, link in enumerate(self.robot.joints):
            heavier = derive_lagrange(_with_link(self.robot, i, mass=2 * link.mass), model.kin)
            wider = derive_lagrange(_with_link(self.robot, i, inertia=tuple(2 * x for x in link.inertia)),
                                    model.kin)
            for factor, other in ((mass_scale[i], heavier), (inertia_scale[i], wider)):
                delta = {"mass": [[other.mass[j][k] - model.mass[j][k] for k in range(n)] for j in range(n)],
                         "christoffel": {(a, b, c): other.christoffel(a, b, c) - model.christoffel(a, b, c)
                                         for a in range(n) for b in range(n) for c in range(n)},
                         "gravity": [other.gravity[j] - model.gravity[j] for j in range(n)]}
                self.terms.append((factor - 1, delta))

    @property
    def trig(self):
        return self.model.trig

    def _sum(self, nominal, pick) -> sp.Expr:
        expr = self.model.expr
        return sp.Add(expr(nominal), *[w * expr(pick(d)) for w, d in self.terms if not pick(d).is_zero])

    def mass_expr(self) -> sp.Matrix:
        n = self.robot.n
        return sp.Matrix(n, n, lambda i, j: self._sum(self.model.mass[i][j], lambda d: d["mass"][i][j]))

    def coriolis_expr(self, qd: sp.Matrix) -> sp.Matrix:
        n = self.robot.n
        return sp.Matrix(n, n, lambda i, j: sp.Add(*[
            self._sum(self.model.christoffel(i, j, k), lambda d: d["christoffel"][(i, j, k)]) * qd[k]
            for k in range(n)]))

    # the interface plant.period uses: LagrangeModel's, over the scaled expressions below
    bind_pose = LagrangeModel.bind_pose
    mass_matrix = LagrangeModel.mass_matrix
    bias = LagrangeModel.bias

    def gravity_expr(self) -> sp.Matrix:
        return sp.Matrix([self._sum(g, lambda d, j=j: d["gravity"][j]) for j, g in enumerate(self.model.gravity)])


def uncertain_plant_step(model: LagrangeModel, substeps: int) -> Program:
    n = model.robot.n
    prog = Program("uncertain_plant_step", f"One servo period of the plant with model error: plant_step "
                   "with per-link mass, inertia and friction factors (simulation hosts only)")
    x, tau, dt, on = plant_inputs(prog, model.robot)
    scale = prog.input("scale", 3 * n, "1", "the plant's [mass, inertia, friction] per link over the "
                       "model's (1: the model)")
    scaled = ScaledModel(model, scale[:n, 0], scale[n:2 * n, 0])
    friction = sp.diag(*[on * scale[2 * n + i] for i in range(n)])
    prog.output("x_next", period(prog, scaled, x, tau, dt, friction, substeps), "rad, rad/s, rad", "state after dt")
    return prog
