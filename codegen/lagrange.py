"""Euler-Lagrange rigid-body dynamics: M(q), C(q, qd) from Christoffel symbols, G(q).

T = 1/2 qd^T M(q) qd with M = sum_i m_i Jv_i^T Jv_i + Jw_i^T I_i Jw_i + diag(armature)
(body-frame angular Jacobians, inertia about the COM in frame i), P = -sum_i m_i g^T p_ci.
All entries are exact trig polynomials (see trigpoly), so M is exactly symmetric,
C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k makes M' - 2C exactly
skew-symmetric, and G = dP/dq exactly.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp
from sympy.polys.rings import PolyElement

from .kinematics import Kinematics, cross, forward_kinematics
from .robot_description import RobotDescription
from .trigpoly import TrigRing, exact


@dataclass
class LagrangeModel:
    """The Lagrangian model as trig polynomials; `*_expr` give SymPy matrices.

    `*_expr(horner=True)` (the default) writes each polynomial in nested Horner form over
    (s_0, c_0, s_1, c_1, ..): the same polynomial with ~20 % fewer operations in the generated
    C.  Nesting a joint's sine and cosine together, not all the sines first, takes the
    ED-7220C's M a + C y + G, C v + G and dG/dq y from 673 to 576 CasADi operations (the tick
    6,624 -> 6,476 instructions, the controller step 2,449 -> 2,319, callgrind -O2).
    Proofs use horner=False, the canonical expanded form."""

    robot: RobotDescription
    kin: Kinematics
    mass: list[list[PolyElement]]             # M[i][j]
    dmass: list[list[list[PolyElement]]]      # dM[k][i][j] = dM_ij / dq_k
    potential: PolyElement                    # P(q)
    gravity: list[PolyElement]                # G_i = dP/dq_i
    _forms: dict = field(default_factory=dict, repr=False)

    def expr(self, p: PolyElement, horner: bool = True) -> sp.Expr:
        """A polynomial as a SymPy expression (cached: every program shares the same nodes)."""
        key = (p, horner)
        if key not in self._forms:
            e = self.trig.to_expr(p)
            if horner and e.is_Add:
                e = sp.horner(e, *[x for pair in zip(self.trig.sin_symbols, self.trig.cos_symbols) for x in pair])
            self._forms[key] = e
        return self._forms[key]

    @property
    def trig(self) -> TrigRing:
        return self.kin.trig

    def christoffel(self, i: int, j: int, k: int) -> PolyElement:
        dm = self.dmass
        return (dm[k][i][j] + dm[j][i][k] - dm[i][j][k]) * self.trig.const(sp.Rational(1, 2))

    def mass_expr(self, horner: bool = True) -> sp.Matrix:
        return sp.Matrix(self.robot.n, self.robot.n, lambda i, j: self.expr(self.mass[i][j], horner))

    def coriolis_expr(self, qd: sp.Matrix, horner: bool = True) -> sp.Matrix:
        n = self.robot.n
        return sp.Matrix(n, n, lambda i, j: sp.Add(*[
            self.expr(self.christoffel(i, j, k), horner) * qd[k] for k in range(n)]))

    def gravity_expr(self, horner: bool = True) -> sp.Matrix:
        return sp.Matrix([self.expr(g, horner) for g in self.gravity])

    def gravity_jacobian_expr(self, horner: bool = True) -> sp.Matrix:
        """dG_i/dq_j (symmetric: the Hessian of P)."""
        n = self.robot.n
        return sp.Matrix(n, n, lambda i, j: self.expr(self.trig.diff_q(self.gravity[i], j), horner))

    def potential_expr(self, horner: bool = True) -> sp.Expr:
        return self.expr(self.potential, horner)

    # -- the interface the programs use (shared with recursive.RecursiveModel) ---------------

    def bind_pose(self, prog) -> None:
        """Nothing to do: every quantity is a polynomial in the trig symbols."""

    def mass_matrix(self, prog) -> sp.Matrix:
        n = self.robot.n
        m = self.mass_expr()
        named = sp.zeros(n, n)
        for i in range(n):
            for j in range(i, n):
                named[i, j] = named[j, i] = prog.let(m[i, j], "m")
        return named

    def bias(self, prog, v) -> sp.Matrix:
        """C(q, v) v + G(q), named."""
        return prog.let_matrix(self.coriolis_expr(v) * v + self.gravity_expr(), "h")

    def gravity_vector(self, prog) -> sp.Matrix:
        return self.gravity_expr()

    def coriolis_times(self, prog, v, y) -> sp.Matrix:
        return self.coriolis_expr(v) * y

    def coriolis_matrix(self, prog, v) -> sp.Matrix:
        return self.coriolis_expr(v)

    def law_torque(self, prog, m, v, y, acc) -> sp.Matrix:
        """M(q) acc + C(q, v) y + G(q), m the named M."""
        return m * acc + self.coriolis_expr(v) * y + self.gravity_expr()

    def potential_energy(self, prog) -> sp.Expr:
        return self.potential_expr()

    def gravity_jacobian_times(self, prog, delta) -> sp.Matrix:
        return self.gravity_jacobian_expr() * delta


def derive_lagrange(robot: RobotDescription, kin: Kinematics | None = None) -> LagrangeModel:
    kin = kin or forward_kinematics(robot.chain)
    trig, n = kin.trig, robot.n
    zero = trig.ring.zero
    mass = [[zero] * n for _ in range(n)]
    potential = zero
    gravity_vec = [trig.const(exact(g)) for g in robot.gravity]
    for i, link in enumerate(joint.link for joint in robot.chain.joints):
        m = trig.const(link.mass)
        rot, com = kin.rotations[i], kin.coms[i]
        jv = [cross(kin.axes[j], [c - o for c, o in zip(com, kin.origins[j])]) for j in range(i + 1)]
        # angular-velocity column j in the link's own frame: R_0i^T a_j
        jw = [[trig.reduce(sum((rot[r][a] * kin.axes[j][r] for r in range(3)), zero))
               for a in range(3)] for j in range(i + 1)]
        inertia = [[trig.const(x) for x in row] for row in link.inertia]
        ijw = [[sum((inertia[a][b] * col[b] for b in range(3)), zero) for a in range(3)] for col in jw]
        for j in range(i + 1):
            for k in range(j, i + 1):
                term = m * sum((jv[j][r] * jv[k][r] for r in range(3)), zero)
                term += sum((jw[j][a] * ijw[k][a] for a in range(3)), zero)
                mass[j][k] += term
        potential -= m * sum((g * c for g, c in zip(gravity_vec, com)), zero)
    for j in range(n):
        mass[j][j] += trig.const(exact(robot.joints[j].armature))
        for k in range(j, n):
            mass[j][k] = trig.reduce(mass[j][k])
            mass[k][j] = mass[j][k]
    potential = trig.reduce(potential)
    dmass = [[[None] * n for _ in range(n)] for _ in range(n)]
    for k in range(n):
        for i in range(n):
            for j in range(i, n):
                dmass[k][i][j] = dmass[k][j][i] = trig.diff_q(mass[i][j], k)
    gravity = [trig.diff_q(potential, i) for i in range(n)]
    return LagrangeModel(robot, kin, mass, dmass, potential, gravity)
