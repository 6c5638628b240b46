"""Rigid-body dynamics by recursions over the chain, written into a Program as named scalars.

For arms whose expanded trig polynomials (lagrange.py) grow too large, 6-7 DoF, the same
M, C and G are computed as a numerical library does, but symbolically, once:
  - M(q) by the composite-rigid-body algorithm (Walker & Orin 1982),
  - rnea(q, v, a) = M(q) a + C(q, v) v + G(q) by recursive Newton-Euler (Luh, Walker & Paul
    1980), the base accelerating at -g,
  - C(q, v) y, the Coriolis matrix of Christoffel symbols times any y, by polarisation: the
    symbols are symmetric in (v, y), so C(q, v) y is the symmetric bilinear form of
    h(v) = C(q, v) v (the RNEA without gravity), which the same recursion gives with each
    product quadratic in the velocity symmetrised, Q(v, y/2) + Q(y/2, v) (y halved once;
    p x (q x x) = q (p.x) - x (p.q) for a dense constant x); it is the very C of
    lagrange.py, so dM/dt - 2C stays skew-symmetric (the Lyapunov proof),
  - G by first moments, G_i = a_i . (H_i x l_i) in link i's frame (H_i: the first moment of
    links i..n-1, l_i: the base's acceleration -g), and its Jacobian along a direction by
    differentiating that recursion along it (in the Panda's tick 210 SX operations, against
    508 through the Newton-Euler wrenches and 694 through base-frame centres of mass),
  - the potential energy from the same first moments.
With calls=True (what the generator uses) M, C v + G and M a + C y + g G (the law's at
g = 1, C y at a = 0, g = 0) are each one shared program over the pose's s_i, c_i
(Program.call), so the C holds each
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
            args = [callee.input(v, len(x), u, v) for v, u, x in vectors]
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

    def rnea(self, prog, v=None, acc=None, gravity=True, y=None) -> list:
        """M(q) acc + C(q, v) y + g G(q), C of Christoffel symbols; y = None means y = v, the
        plain recursive Newton-Euler.  Terms of a None argument are left out; gravity is
        True (g = 1), False (g = 0) or an expression for g (the shared law's input).

        With y != v every product quadratic in the velocity, Q(v, v), is replaced by its
        symmetric bilinear form 1/2 (Q(v, y) + Q(y, v)): h(v) = C(q, v) v is built from such
        products by linear steps, so this gives the polarisation of h, C(q, v) y."""
        rot, n = self._rot(prog), self.robot.n
        zero = [ZERO] * 3
        bilinear = y is not None
        if bilinear:      # y halved once: Q(v, y/2) + Q(y/2, v) is the symmetric form, no 1/2 per product
            y = [prog.let(sp.Rational(1, 2) * e, "yh") for e in y]

        def pair(f, a, b):
            return add(f(a, b), f(b, a)) if bilinear else f(a, a)

        def cross_cross(p, q, x):
            """pair of p x (q x x) for a constant x, by p x (q x x) = q (p.x) - x (p.q): three
            named dot products instead of four crosses."""
            nonzero = [k for k in range(3) if x[k] != 0]
            if not nonzero:
                return zero
            if len(nonzero) == 1:     # x = d e_k: the same identity, d factored out of each entry
                k = nonzero[0]
                d, others = x[k], [j for j in range(3) if j != k]
                if bilinear:
                    out = [d * prog.let(q[j] * p[k] + p[j] * q[k], "cc") for j in range(3)]
                    out[k] = -2 * d * prog.let(sp.Add(*(p[j] * q[j] for j in others)), "cc")
                else:
                    out = [d * prog.let(p[j] * p[k], "cc") for j in range(3)]
                    out[k] = -d * prog.let(sp.Add(*(p[j] ** 2 for j in others)), "cc")
                return out
            px = prog.let(dot(p, x), "px")
            if not bilinear:
                pp = prog.let(dot(p, p), "pp")
                return [p[k] * px - x[k] * pp for k in range(3)]
            qx, pq = prog.let(dot(q, x), "qx"), prog.let(dot(p, q), "pq")
            return [q[k] * px + p[k] * qx - 2 * x[k] * pq for k in range(3)]

        w = wy = wd = zero
        weight = {True: 1, False: 0}.get(gravity, gravity)
        lin = [-exact(g) * weight for g in self.robot.gravity]
        wrench = []
        for i, joint in enumerate(self.joints):
            r, t, a = rot[i], list(joint.translation), list(joint.axis)
            lin = _name(prog, rotate_back(r, add(lin, cross(wd, t), cross_cross(w, wy, t))), "vd")
            w_parent, wy_parent = rotate_back(r, w), rotate_back(r, wy)
            spin = scale(v[i], a) if v is not None else zero
            spin_y = scale(y[i], a) if bilinear else spin
            w = _name(prog, add(w_parent, spin), "w")
            wy = _name(prog, add(wy_parent, spin_y), "wy") if bilinear else w
            turn = add(cross(w_parent, spin_y), cross(wy_parent, spin)) if bilinear else cross(w_parent, spin)
            wd = _name(prog, add(rotate_back(r, wd), scale(acc[i], a) if acc is not None else zero, turn), "wd")
            body = joint.link
            inertia, first_moment = body.inertia, scale(body.mass, list(body.com))      # h = m c
            force = _name(prog, add(scale(body.mass, lin), cross(wd, first_moment),
                                    cross_cross(w, wy, first_moment)), "F")
            moment = _name(prog, add(rotate(inertia, wd), pair(lambda p, q: cross(p, rotate(inertia, q)), w, wy)), "N")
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
            rjr = self._turned_inertia(prog, i, inertia, r)
            tt, th = dot(t, t), dot(t, hr)
            pm, ph, pj = comp[i - 1]
            joined = [[None] * 3 for _ in range(3)]
            for a in range(3):                  # symmetric: the upper triangle, mirrored
                for b in range(a, 3):
                    jr = rjr[a][b]                                          # (R J R^T)_ab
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

    def _turned_inertia(self, prog, i: int, inertia, r) -> list:
        """R_i J R_i^T of a symmetric J, R_i = P_i Rot(a_i, q_i).  About a coordinate axis
        k (a = +-e_k, the plane axes u, w after it), Rot J Rot^T is J with
            uu = J_uu - s^2 E - 2cs J_uw,  ww = J_ww + s^2 E + 2cs J_uw,  uw = cs E + (1 - 2s^2) J_uw,
            uk = c J_uk - s J_wk,  wk = s J_uk + c J_wk,  kk = J_kk     (E = J_uu - J_ww)
        (c^2 + s^2 = 1), then permuted by the exact P_i (the Panda's M: 590 SX operations
        against 614 through R J's columns).  Any other axis: R J R^T by its columns."""
        joint = self.joints[i]
        axis = [exact(x) for x in joint.axis]
        k = next((k for k in range(3) if abs(axis[k]) == 1), None)
        if k is None:
            rj = [rotate(r, [inertia[m][col] for m in range(3)]) for col in range(3)]   # columns of R J
            return [[dot([rj[m][a] for m in range(3)], r[b]) for b in range(3)] for a in range(3)]
        u, w = (k + 1) % 3, (k + 2) % 3
        c, s = self.trig.cos_symbols[i], axis[k] * self.trig.sin_symbols[i]
        s2, cs = prog.let(s * s, "s2"), prog.let(c * s, "cs")
        e = prog.let(inertia[u][u] - inertia[w][w], "E")
        turn_e, turn_uw = prog.let(s2 * e, "sE"), prog.let(2 * cs * inertia[u][w], "cJ")
        x = [[None] * 3 for _ in range(3)]
        x[u][u] = prog.let(inertia[u][u] - turn_e - turn_uw, "Jr")
        x[w][w] = prog.let(inertia[w][w] + turn_e + turn_uw, "Jr")
        x[u][w] = x[w][u] = prog.let(cs * e + (1 - 2 * s2) * inertia[u][w], "Jr")
        x[u][k] = x[k][u] = prog.let(c * inertia[u][k] - s * inertia[w][k], "Jr")
        x[w][k] = x[k][w] = prog.let(s * inertia[u][k] + c * inertia[w][k], "Jr")
        x[k][k] = inertia[k][k]
        rot = joint.rotation
        return [[sp.expand(sp.Add(*(rot[a][m] * rot[b][l] * x[m][l] for m in range(3) for l in range(3))))
                 for b in range(3)] for a in range(3)]

    def bias(self, prog, v) -> sp.Matrix:
        """C(q, v) v + G(q), named."""
        if self._inline is not self:
            return self._call(prog, "bias", "C(q, v) v + G(q)", "N m", [("v", "rad/s", v)],
                              lambda callee, model, v: model.bias(callee, v))
        return sp.Matrix(self.rnea(prog, v=v))

    def gravity_vector(self, prog) -> sp.Matrix:
        return self._gravity_terms(prog)[0]

    def coriolis_times(self, prog, v, y) -> sp.Matrix:
        """C(q, v) y by the polarised velocity recursion (called: the law's, at a = 0 without
        gravity, whose zeros add exact zeros)."""
        if self._inline is not self:
            return self._law_call(prog, v, y, sp.zeros(self.robot.n, 1), 0)
        return sp.Matrix(self.rnea(prog, v=list(v), y=list(y), gravity=False))

    def law_torque(self, prog, m, v, y, acc) -> sp.Matrix:
        """M(q) acc + C(q, v) y + G(q) in one recursion (m, the named M, is not needed)."""
        if self._inline is not self:
            return self._law_call(prog, v, y, acc, 1)
        return sp.Matrix(self.rnea(prog, v=list(v), acc=list(acc), y=list(y)))

    def _law_call(self, prog, v, y, acc, weight) -> sp.Matrix:
        """The shared rb_law_torque(s, c, v, y, a, g) = M(q) a + C(q, v) y + g G(q): the law's
        torque (g = 1) and C(q, v) y (a = 0, g = 0) are one C function."""
        return self._call(prog, "law_torque", "M(q) a + C(q, v) y + g G(q)", "N m",
                          [("v", "rad/s", v), ("y", "rad/s", y), ("a", "rad/s^2", acc),
                           ("g", "1", sp.Matrix([weight]))],
                          lambda callee, model, v, y, a, g: sp.Matrix(
                              model.rnea(callee, v=list(v), acc=list(a), y=list(y), gravity=g[0])))

    def coriolis_matrix(self, prog, v) -> sp.Matrix:
        n = self.robot.n
        cols = [self.coriolis_times(prog, v, sp.Matrix([int(k == j) for k in range(n)])) for j in range(n)]
        return sp.Matrix.hstack(*cols)

    def potential_energy(self, prog):
        """-g . sum_k m_k c_k in the base frame = l_0 . H_0 + M (-g) . t_0 (the first moments
        below; M the arm's mass, t_0 the first joint's origin)."""
        return self._gravity_terms(prog)[2]

    def gravity_jacobian_times(self, prog, delta) -> sp.Matrix:
        """dG/dq delta, from the gravity terms below differentiated along delta in the link
        frames.  R_i = P_i Rot(a_i, q_i) turns by R_i [a_i]x delta_i, so a parent vector seen
        from the child, R_i^T x, changes by R_i^T dx - delta_i a_i x (R_i^T x), and a child
        vector seen from the parent, R_i y, by R_i (dy + delta_i a_i x y)."""
        return self._gravity_terms(prog, delta)[1]

    def _gravity_terms(self, prog, delta=None) -> tuple:
        """G(q) and (given delta) dG/dq delta by first moments: G_i = a_i . (H_i x l_i), where,
        in frame i, l_i = R_i^T l_(i-1) is the base's acceleration -g (l_(-1) = -g) and
        H_i = m_i c_i + M_(i+1) t_(i+1) + R_(i+1) H_(i+1) the first moment of links i..n-1 about
        origin i (M_(i+1) their mass beyond i): the moment the Newton-Euler recursion's
        gravity-only wrenches sum to, without carrying forces.  Returns (G, dG/dq delta or
        None, the potential energy)."""
        rot, n = self._rot(prog), self.robot.n
        lin, dlin = [-exact(g) for g in self.robot.gravity], [ZERO] * 3
        frames = []
        for i, joint in enumerate(self.joints):
            lin = _name(prog, rotate_back(rot[i], lin), "gl")
            if delta is not None:
                dlin = _name(prog, add(rotate_back(rot[i], dlin), scale(-delta[i], cross(list(joint.axis), lin))),
                             "dgl")
            frames.append((lin, dlin))
        grav, dgrav = [ZERO] * n, [ZERO] * n
        h = dh = [ZERO] * 3
        beyond = 0                                   # the mass of links i+1..n-1
        for i in reversed(range(n)):
            joint = self.joints[i]
            own = scale(joint.link.mass, list(joint.link.com))
            if i + 1 < n:
                r1, t1, a1 = rot[i + 1], list(self.joints[i + 1].translation), list(self.joints[i + 1].axis)
                if delta is not None:
                    dh = _name(prog, rotate(r1, add(dh, scale(delta[i + 1], cross(a1, h)))), "dgh")
                h = _name(prog, add(own, scale(beyond, t1), rotate(r1, h)), "gh")
            else:
                h = own
            beyond += joint.link.mass
            lin, dlin = frames[i]
            axis = list(joint.axis)
            grav[i] = dot(axis, cross(h, lin))
            if delta is not None:
                dgrav[i] = prog.let(dot(axis, add(cross(dh, lin), cross(h, dlin))), "dG")
        up = [-exact(g) for g in self.robot.gravity]
        potential = dot(frames[0][0], h) + beyond * dot(up, list(self.joints[0].translation))
        return sp.Matrix(grav), (sp.Matrix(dgrav) if delta is not None else None), potential
