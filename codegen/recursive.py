"""Rigid-body dynamics by recursions over the chain, written into a Program as named scalars.

For arms whose expanded trig polynomials (lagrange.py) grow too large, 6-7 DoF, the same
M, C and G are computed as a numerical library does, but symbolically, once:
  - M(q) by the composite-rigid-body algorithm (Walker & Orin 1982),
  - rnea(q, v, a) = M(q) a + C(q, v) v + G(q) by recursive Newton-Euler (Luh, Walker & Paul
    1980), the base accelerating at -g,
  - C(q, v) y, the Coriolis matrix of Christoffel symbols times any y, by polarisation: the
    symbols are symmetric in (v, y), so C(q, v) y is the symmetric bilinear form of
    h(v) = C(q, v) v (the RNEA without gravity), which the same recursion gives with each
    product quadratic in the velocity symmetrised; it is the very C of lagrange.py, so
    dM/dt - 2C stays skew-symmetric (the Lyapunov proof),
  - G's Jacobian along a direction by differentiating the gravity recursion along it in the
    link frames (560 SX operations for the Panda, against 694 from base-frame centres of mass),
  - the potential energy from the centres of mass in the base frame.
With calls=True (what the generator uses) M, C v + G, C y and the law's M a + C y + G are
each one shared program over the pose's s_i, c_i (Program.call), so the C holds each
recursion once however many functions use it; inlined() is the same model writing them
into the program, for a function whose cost matters more than its size (the firmware tick).
Each link's rotation is its exact placement times Rodrigues' formula in s_i = sin q_i,
c_i = cos q_i (bound by dynamics.trig_assignments), so the chain's exact zeros and ones
vanish before CasADi sees them, and vector entries are named (Program.let) so that trees
stay small and CasADi's CSE sees the sharing.  tests/test_recursive.py proves M, C, G equal
to the Lagrangian ones symbolically for small arms; tests/test_pinocchio.py numerically
for 6-7 DoF arms.
"""
from __future__ import annotations

import sympy as sp

from .program import Program
from .robot_description import RobotDescription
from .trigpoly import TrigRing, exact

ZERO = sp.Integer(0)


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def add(*vs):
    return [sp.Add(*(v[k] for v in vs)) for k in range(3)]


def scale(x, v):
    return [x * e for e in v]


def rotate(r, v):
    """R v."""
    return [sp.Add(*(r[i][k] * v[k] for k in range(3))) for i in range(3)]


def rotate_back(r, v):
    """R^T v: a parent-frame vector in the child's frame."""
    return [sp.Add(*(r[k][i] * v[k] for k in range(3))) for i in range(3)]


def dot(a, b):
    return sp.Add(*(x * y for x, y in zip(a, b)))


def _name(prog, v, hint):
    return [prog.let(x, hint) for x in v]


class RecursiveModel:
    """M, C, G of the robot's chain by recursions; the interface of lagrange.LagrangeModel
    that the programs use (see dynamics.py)."""

    def __init__(self, robot: RobotDescription, calls: bool = False):
        self.robot = robot
        self.trig = TrigRing(robot.n)
        self.joints = robot.chain.joints
        self._poses: dict[int, list] = {}
        self._inline = RecursiveModel(robot) if calls else self
        self._shared: dict[str, Program] = {}

    def inlined(self) -> "RecursiveModel":
        """This model with every recursion written into the calling program (no calls)."""
        return self._inline

    def _call(self, prog, name: str, doc: str, unit: str, vectors: list, body) -> sp.Matrix:
        """The shared program rb_<name>(s, c, *vectors) at the pose bound last in `prog` and
        the given vectors ((input name, unit, value) each); body(callee, inline model, *input
        symbols) gives its one output, which is returned."""
        n = self.robot.n
        if name not in self._shared:
            callee = Program(f"rb_{name}", doc)
            s = callee.input("s", n, "1", "sin q")
            c = callee.input("c", n, "1", "cos q")
            args = [callee.input(v, n, u, v) for v, u, _ in vectors]
            for i in range(n):
                callee.assignments.append((self.trig.sin_symbols[i], s[i]))
                callee.assignments.append((self.trig.cos_symbols[i], c[i]))
            self._inline.bind_pose(callee)
            callee.output("out", body(callee, self._inline, *args), unit, doc)
            self._shared[name] = callee
        args = [sp.Matrix(self.trig.sin_symbols), sp.Matrix(self.trig.cos_symbols), *(x for _, _, x in vectors)]
        return prog.call(self._shared[name], args, name)[0]

    # -- the pose: link rotations at the trig symbols bound last in a program ---------------

    def bind_pose(self, prog) -> None:
        """Called right after s_i, c_i are (re)assigned in `prog`: name this pose's rotations."""
        rots = []
        for i, joint in enumerate(self.joints):
            s, c = self.trig.sin_symbols[i], self.trig.cos_symbols[i]
            a = joint.axis
            skew = [[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]
            rodrigues = [[(c if r == k else 0) + s * skew[r][k] + (1 - c) * a[r] * a[k]
                          for k in range(3)] for r in range(3)]
            rot = [[sp.expand(sp.Add(*(joint.rotation[r][m] * rodrigues[m][k] for m in range(3))))
                    for k in range(3)] for r in range(3)]
            rots.append([_name(prog, row, "R") for row in rot])
        self._poses[id(prog)] = rots

    def _rot(self, prog):
        return self._poses[id(prog)]

    # -- recursive Newton-Euler ---------------------------------------------------------------

    def rnea(self, prog, v=None, acc=None, gravity: bool = True, y=None) -> list:
        """M(q) acc + C(q, v) y + G(q), C of Christoffel symbols; y = None means y = v, the
        plain recursive Newton-Euler.  Terms of a None argument (or of gravity) are left out.

        With y != v every product quadratic in the velocity, Q(v, v), is replaced by its
        symmetric bilinear form 1/2 (Q(v, y) + Q(y, v)): h(v) = C(q, v) v is built from such
        products by linear steps, so this gives the polarisation of h, C(q, v) y."""
        rot, n = self._rot(prog), self.robot.n
        zero = [ZERO] * 3
        bilinear = y is not None

        def sym(f, a, b):
            return scale(sp.Rational(1, 2), add(f(a, b), f(b, a))) if bilinear else f(a, a)

        w = wy = wd = zero
        lin = [-exact(g) for g in self.robot.gravity] if gravity else zero
        wrench = []
        for i, joint in enumerate(self.joints):
            r, t, a = rot[i], list(joint.translation), list(joint.axis)
            lin = _name(prog, rotate_back(r, add(lin, cross(wd, t), sym(lambda p, q: cross(p, cross(q, t)), w, wy))),
                        "vd")
            w_parent, wy_parent = rotate_back(r, w), rotate_back(r, wy)
            spin = scale(v[i], a) if v is not None else zero
            spin_y = scale(y[i], a) if bilinear else spin
            w = _name(prog, add(w_parent, spin), "w")
            wy = _name(prog, add(wy_parent, spin_y), "wy") if bilinear else w
            turn = (scale(sp.Rational(1, 2), add(cross(w_parent, spin_y), cross(wy_parent, spin))) if bilinear
                    else cross(w_parent, spin))
            wd = _name(prog, add(rotate_back(r, wd), scale(acc[i], a) if acc is not None else zero, turn), "wd")
            body = joint.link
            com, inertia = list(body.com), body.inertia
            force = _name(prog, scale(body.mass, add(lin, cross(wd, com),
                                                     sym(lambda p, q: cross(p, cross(q, com)), w, wy))), "F")
            moment = _name(prog, add(rotate(inertia, wd), sym(lambda p, q: cross(p, rotate(inertia, q)), w, wy)), "N")
            wrench.append((force, moment))
        tau = [ZERO] * n
        f = nm = [ZERO] * 3
        for i in reversed(range(n)):
            joint = self.joints[i]
            if i + 1 < n:
                r1, t1 = rot[i + 1], list(self.joints[i + 1].translation)
                f_up = rotate(r1, f)
                n_up = add(rotate(r1, nm), cross(t1, f_up))
            else:
                f_up = n_up = [ZERO] * 3
            force, moment = wrench[i]
            f = _name(prog, add(force, f_up), "f")
            nm = _name(prog, add(moment, n_up, cross(list(joint.link.com), force)), "n")
            tau[i] = dot(list(joint.axis), nm)
            if acc is not None:
                tau[i] += exact(self.robot.joints[i].armature) * acc[i]
        return _name(prog, tau, "tau")

    # -- the interface the programs use ----------------------------------------------------

    def mass_matrix(self, prog) -> sp.Matrix:
        """M(q), armature included, by composite inertias: mass, first moment and inertia
        about the link origin, carried into the parent's frame."""
        if self._inline is not self:
            return self._call(prog, "mass_matrix", "M(q), armature included (row-major n x n)", "kg m^2", [],
                              lambda callee, model: model.mass_matrix(callee))
        rot, n = self._rot(prog), self.robot.n
        comp = []
        for joint in self.joints:
            b = joint.link
            c = list(b.com)
            cc = dot(c, c)
            inertia = [[b.inertia[i][k] + b.mass * ((cc if i == k else 0) - c[i] * c[k]) for k in range(3)]
                       for i in range(3)]
            comp.append((b.mass, scale(b.mass, c), inertia))
        for i in reversed(range(1, n)):
            m, h, inertia = comp[i]
            r, t = rot[i], list(self.joints[i].translation)
            hr = rotate(r, h)
            rj = [rotate(r, [inertia[k][col] for k in range(3)]) for col in range(3)]   # columns of R J
            tt, th = dot(t, t), dot(t, hr)
            pm, ph, pj = comp[i - 1]
            joined = [[None] * 3 for _ in range(3)]
            for a in range(3):                  # symmetric: the upper triangle, mirrored
                for b in range(a, 3):
                    jr = dot([rj[k][a] for k in range(3)], r[b])          # (R J R^T)_ab
                    joined[a][b] = joined[b][a] = prog.let(
                        pj[a][b] + jr + m * ((tt if a == b else 0) - t[a] * t[b])
                        + (2 * th if a == b else 0) - t[a] * hr[b] - hr[a] * t[b], "Jc")
            comp[i - 1] = (pm + m, _name(prog, add(ph, scale(m, t), hr), "hc"), joined)
        out = sp.zeros(n, n)
        for i in range(n):
            _, h, inertia = comp[i]
            a = list(self.joints[i].axis)
            moment = _name(prog, rotate(inertia, a), "Sn")
            force = _name(prog, cross(a, h), "Sf")
            out[i, i] = prog.let(dot(a, moment) + exact(self.robot.joints[i].armature), "m")
            for j in reversed(range(i)):
                r, t = rot[j + 1], list(self.joints[j + 1].translation)
                force = _name(prog, rotate(r, force), "Sf")
                moment = _name(prog, add(rotate(r, moment), cross(t, force)), "Sn")
                out[i, j] = out[j, i] = prog.let(dot(list(self.joints[j].axis), moment), "m")
        return out

    def bias(self, prog, v) -> sp.Matrix:
        """C(q, v) v + G(q), named."""
        if self._inline is not self:
            return self._call(prog, "bias", "C(q, v) v + G(q)", "N m", [("v", "rad/s", v)],
                              lambda callee, model, v: model.bias(callee, v))
        return sp.Matrix(self.rnea(prog, v=v))

    def gravity_vector(self, prog) -> sp.Matrix:
        return sp.Matrix(self.rnea(prog))

    def coriolis_times(self, prog, v, y) -> sp.Matrix:
        """C(q, v) y by the polarised velocity recursion."""
        if self._inline is not self:
            return self._call(prog, "coriolis_times", "C(q, v) y, C of Christoffel symbols", "N m",
                              [("v", "rad/s", v), ("y", "rad/s", y)],
                              lambda callee, model, v, y: model.coriolis_times(callee, v, y))
        return sp.Matrix(self.rnea(prog, v=list(v), y=list(y), gravity=False))

    def law_torque(self, prog, m, v, y, acc) -> sp.Matrix:
        """M(q) acc + C(q, v) y + G(q) in one recursion (m, the named M, is not needed)."""
        if self._inline is not self:
            return self._call(prog, "law_torque", "M(q) a + C(q, v) y + G(q)", "N m",
                              [("v", "rad/s", v), ("y", "rad/s", y), ("a", "rad/s^2", acc)],
                              lambda callee, model, v, y, a: model.law_torque(callee, None, v, y, a))
        return sp.Matrix(self.rnea(prog, v=list(v), acc=list(acc), y=list(y)))

    def coriolis_matrix(self, prog, v) -> sp.Matrix:
        n = self.robot.n
        cols = [self.coriolis_times(prog, v, sp.Matrix([int(k == j) for k in range(n)])) for j in range(n)]
        return sp.Matrix.hstack(*cols)

    def _base_frames(self, prog):
        """Per link, base-frame (axis, origin, centre of mass, mass), named."""
        rot = self._rot(prog)
        r0 = [[sp.Integer(int(i == k)) for k in range(3)] for i in range(3)]
        p0 = [ZERO] * 3
        out = []
        for i, joint in enumerate(self.joints):
            p0 = _name(prog, add(p0, rotate(r0, list(joint.translation))), "p")
            r0 = [_name(prog, [dot(r0[a], [rot[i][m][b] for m in range(3)]) for b in range(3)], "R0")
                  for a in range(3)]
            axis = _name(prog, rotate(r0, list(joint.axis)), "ax")
            com = _name(prog, add(p0, rotate(r0, list(joint.link.com))), "pc")
            out.append((axis, p0, com, joint.link.mass))
        return out

    def potential_energy(self, prog):
        g = [exact(x) for x in self.robot.gravity]
        return -sp.Add(*(m * dot(g, com) for _, _, com, m in self._base_frames(prog)))

    def gravity_jacobian_times(self, prog, delta) -> sp.Matrix:
        """dG/dq delta: the gravity-only Newton-Euler recursion and its derivative along delta,
        both in the link frames (no base-frame kinematics).  R_i = P_i Rot(a_i, q_i) turns by
        R_i [a_i]x delta_i, so a parent vector seen from the child, R_i^T x, changes by
        R_i^T dx - delta_i a_i x (R_i^T x), and a child vector seen from the parent, R_i y, by
        R_i (dy + delta_i a_i x y)."""
        rot, n = self._rot(prog), self.robot.n
        lin = [-exact(g) for g in self.robot.gravity]          # the base accelerating at -g
        dlin = [ZERO] * 3
        accelerations = []
        for i, joint in enumerate(self.joints):
            lin = _name(prog, rotate_back(rot[i], lin), "gl")
            dlin = _name(prog, add(rotate_back(rot[i], dlin), scale(-delta[i], cross(list(joint.axis), lin))), "dgl")
            accelerations.append((lin, dlin))
        out = [ZERO] * n
        f = nm = df = dnm = [ZERO] * 3
        for i in reversed(range(n)):
            if i + 1 < n:
                r1, t1, a1 = rot[i + 1], list(self.joints[i + 1].translation), list(self.joints[i + 1].axis)
                f_up = rotate(r1, f)
                n_up = add(rotate(r1, nm), cross(t1, f_up))
                df_up = rotate(r1, add(df, scale(delta[i + 1], cross(a1, f))))
                dn_up = add(rotate(r1, add(dnm, scale(delta[i + 1], cross(a1, nm)))), cross(t1, df_up))
            else:
                f_up = n_up = df_up = dn_up = [ZERO] * 3
            body = self.joints[i].link
            lin, dlin = accelerations[i]
            force, dforce = scale(body.mass, lin), scale(body.mass, dlin)
            f, df = _name(prog, add(force, f_up), "gf"), _name(prog, add(dforce, df_up), "dgf")
            nm = _name(prog, add(n_up, cross(list(body.com), force)), "gn")
            dnm = _name(prog, add(dn_up, cross(list(body.com), dforce)), "dgn")
            out[i] = prog.let(dot(list(self.joints[i].axis), dnm), "dG")
        return sp.Matrix(out)
