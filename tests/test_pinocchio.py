"""Our dynamics equal Pinocchio's (`pin`, an independent C++ library) for arms imported from
the URDFs of `example-robot-data`, and for the DH ED-7220C exported to URDF.

M, C(q, qd) qd, G and the frictionless forward dynamics, 1e-9 relative, at random states.
Ours are the generated functions evaluated by CasADi (the graph the C is written from;
tests/test_codegen_reference.py ties that C to the same graph for the ED-7220C).  Joints of
the URDF off our chain are locked at 0 in Pinocchio too (buildReducedModel)."""
from importlib.metadata import distribution
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from codegen import dynamics                              # noqa: E402
from codegen.export import to_casadi                      # noqa: E402
from codegen.pipeline import rigid_body_model             # noqa: E402
from codegen.robot_description import load_robot          # noqa: E402
from codegen.urdf_description import identifier, load_urdf  # noqa: E402
from codegen.urdf_export import to_urdf                   # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ROBOTS = Path(distribution("example-robot-data").locate_file("cmeel.prefix/share/example-robot-data/robots"))
ARMS = {  # name: (URDF under example-robot-data's robots/, tip link)
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link8"),
    # other makers' arms, unchanged: fingers off the chain, mixed-case names, a link and a
    # joint of the same name
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
    "z1": ("z1_description/urdf/z1.urdf", "gripperMover"),
    "so100": ("so_arm_description/urdf/so100.urdf", "jaw"),
}
COUNT = 25


class Ours:
    """M, C qd, G and FD of a robot description, from the programs the C is generated from."""

    def __init__(self, robot):
        self.n = robot.n
        model = rigid_body_model(robot)
        programs = [dynamics.mass_matrix(model), dynamics.coriolis_matrix(model), dynamics.gravity(model),
                    dynamics.forward_dynamics(model)]
        self.f = {p.name: to_casadi(p, "t") for p in programs}

    def mass(self, q):
        return np.array(self.f["mass_matrix"](q)).reshape(self.n, self.n)

    def coriolis_qd(self, q, qd):
        return np.array(self.f["coriolis_matrix"](q, qd)).reshape(self.n, self.n) @ qd

    def gravity(self, q):
        return np.array(self.f["gravity"](q)).ravel()

    def fd(self, q, qd, tau):
        return np.array(self.f["forward_dynamics"](q, qd, tau, np.zeros(self.n), 0.0)).ravel()


class Theirs:
    """Pinocchio's model of the URDF reduced to our chain's joints (the others locked at 0)."""

    def __init__(self, urdf: Path, joint_names):
        full = pin.buildModelFromUrdf(str(urdf))
        lock = [i for i in range(1, full.njoints) if identifier(full.names[i]) not in joint_names]
        self.model = pin.buildReducedModel(full, lock, pin.neutral(full)) if lock else full
        assert [identifier(self.model.names[i]) for i in range(1, self.model.njoints)] == list(joint_names)
        self.data = self.model.createData()

    def config(self, q):
        """Our joint angles as Pinocchio's configuration (a continuous joint is cos, sin)."""
        out = []
        for k, joint in enumerate(self.model.joints[1:]):
            out += [np.cos(q[k]), np.sin(q[k])] if joint.nq == 2 else [q[k]]
        return np.array(out)

    def mass(self, q):
        m = pin.crba(self.model, self.data, self.config(q))
        return np.triu(m) + np.triu(m, 1).T

    def coriolis_qd(self, q, qd):
        x = self.config(q)
        return pin.rnea(self.model, self.data, x, qd, 0 * qd) - pin.computeGeneralizedGravity(
            self.model, self.data, x)

    def gravity(self, q):
        return pin.computeGeneralizedGravity(self.model, self.data, self.config(q))

    def fd(self, q, qd, tau):
        return pin.aba(self.model, self.data, self.config(q), qd, tau)


def assert_close(actual, expected, rtol=1e-9):
    scale = np.max(np.abs(expected))
    assert scale > 0
    np.testing.assert_allclose(actual, expected, rtol=0, atol=rtol * scale)


def compare(ours: Ours, theirs: Theirs, robot, seed: int):
    rng = np.random.default_rng(seed)
    lo = np.array([j.q_min for j in robot.joints])
    hi = np.array([j.q_max for j in robot.joints])
    qd_max = np.array([j.qd_max for j in robot.joints])
    tau_max = np.array([j.tau_max for j in robot.joints])
    for _ in range(COUNT):
        q = rng.uniform(lo, hi)
        qd = rng.uniform(-1, 1, robot.n) * qd_max
        tau = rng.uniform(-1, 1, robot.n) * tau_max
        assert_close(ours.mass(q), theirs.mass(q))
        assert_close(ours.coriolis_qd(q, qd), theirs.coriolis_qd(q, qd))
        assert_close(ours.gravity(q), theirs.gravity(q))
        assert_close(ours.fd(q, qd, tau), theirs.fd(q, qd, tau))


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_imported_arm_equals_pinocchio(arm):
    path, tip = ARMS[arm]
    robot = load_urdf(ROBOTS / path, tip)
    compare(Ours(robot), Theirs(ROBOTS / path, robot.joint_names), robot, seed=len(arm))


def test_test_arm_with_skew_axes_and_merged_links_equals_pinocchio():
    urdf = ROOT / "tests" / "robots" / "wrist3.urdf"
    robot = load_urdf(urdf, "tool")
    compare(Ours(robot), Theirs(urdf, robot.joint_names), robot, seed=3)


def test_ed7220c_exported_to_urdf_equals_pinocchio_and_reloads_unchanged(tmp_path):
    """The DH ED-7220C written as URDF: Pinocchio's rigid body equals ours (armature is not
    URDF; Pinocchio gets it as model.armature), and a robot TOML over that URDF that gives
    the armature and friction back generates the same dynamics as the DH file."""
    ed = load_robot(ROOT / "codegen" / "robots" / "ed7220c.toml")
    urdf = tmp_path / "ed7220c.urdf"
    urdf.write_text(to_urdf(ed))
    theirs = Theirs(urdf, ed.joint_names)
    theirs.model.armature = np.array([j.armature for j in ed.joints])
    ours = Ours(ed)
    compare(ours, theirs, ed, seed=5)

    lines = ['[robot]', 'name = "ed7220c_urdf"', 'urdf = "ed7220c.urdf"', 'tip = "wrist_roll_link"']
    for j in ed.joints:
        f = j.friction
        lines += ["[[joints]]", f'name = "{j.name}"', f"armature = {j.armature!r}", "[joints.friction]"]
        lines += [f"{k} = {getattr(f, k)!r}" for k in ("sigma0", "sigma1", "sigma2", "fc", "fs", "vs",
                                                     "stribeck_exponent")]
    toml = tmp_path / "ed7220c_urdf.toml"
    toml.write_text("\n".join(lines) + "\n")
    back = load_robot(toml)
    fields = lambda j: (j.name, j.armature, j.q_min, j.q_max, j.qd_max, j.tau_max, j.friction)  # noqa: E731
    assert [fields(j) for j in back.joints] == [fields(j) for j in ed.joints]
    reloaded = Ours(back)
    rng = np.random.default_rng(9)
    for _ in range(COUNT):
        q = rng.uniform(-2, 2, ed.n)
        qd, tau = rng.uniform(-1, 1, ed.n), rng.uniform(-5, 5, ed.n)
        np.testing.assert_allclose(reloaded.mass(q), ours.mass(q), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(reloaded.coriolis_qd(q, qd), ours.coriolis_qd(q, qd), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(reloaded.gravity(q), ours.gravity(q), rtol=1e-13, atol=1e-13)
        np.testing.assert_allclose(reloaded.fd(q, qd, tau), ours.fd(q, qd, tau), rtol=1e-12, atol=1e-12)
