"""robot.toml -> generated/<name>/: the codegen pipeline and its freshness check.

kinematics -> Lagrange -> friction -> programs -> export.  A run whose robot file,
generator sources and tool versions are unchanged (the fingerprint in the manifest)
and whose files are intact does nothing, without importing SymPy or CasADi.
"""
from __future__ import annotations

import hashlib
import json
import os
import sys
from importlib.metadata import version
from pathlib import Path

import ftc_input

from .friction import state_count
from .progress import Progress, stage
from .robot_description import RobotDescription, RobotFileError, load_robot

GENERATOR_VERSION = "0.1.0"
CODEGEN_DIR = Path(__file__).resolve().parent
REPO_DIR = CODEGEN_DIR.parent
# Rigid-body sub-steps per plant period: 1 keeps the 10 s / 1 kHz rollout inside its
# 10 ms budget; the accuracy this gives against a tight reference is in tests/test_plant.py.
PLANT_SUBSTEPS = 1
# Up to this many joints M, C, G are expanded trig polynomials (lagrange.py): the cheapest C
# for small arms; above, they are recursions (recursive.py), whose size grows like n^2.
LAGRANGE_MAX_JOINTS = 5
# Above this many joints generation is refused rather than left to run for long: a 12-joint
# arm took 47 s of CPU and wrote 2.0 MB of C (the 7-joint Panda: 20 s, 0.7 MB; with the
# shared recursions, recursive.py: 6 s, 0.44 MB: bench/panda.py).
MAX_JOINTS = 12


def fingerprint(robot: RobotDescription) -> str:
    """Everything the generated files depend on."""
    h = hashlib.sha256()
    h.update(robot.sha256.encode())
    for path in sorted(CODEGEN_DIR.glob("*.py")) + [Path(ftc_input.__file__)]:   # and the file reader
        h.update(path.name.encode() + b"\0" + path.read_bytes())
    for package in ("sympy", "casadi"):
        h.update(f"{package}={version(package)}".encode())
    h.update(f"substeps={PLANT_SUBSTEPS}".encode())
    return h.hexdigest()


def display_source(path: str) -> str:
    """The robot file as it appears in banners: repo-relative, so output does not depend on
    where the checkout lives; a file of the running Python environment (an installed package's
    robot) or from outside the checkout by its name, so output does not depend on where that
    environment lives or on its Python version (a venv inside the checkout put
    `.venv/lib/python3.11/site-packages/...` into every banner)."""
    p, environment = Path(path).resolve(), Path(sys.prefix).resolve()
    if p.is_relative_to(environment) and not REPO_DIR.is_relative_to(environment):
        return p.name
    try:
        return p.relative_to(REPO_DIR).as_posix()
    except ValueError:
        return p.name


def is_fresh(robot: RobotDescription, out_dir: Path) -> bool:
    manifest_path = out_dir / "manifest.json"
    try:
        manifest = json.loads(manifest_path.read_text())
    except (OSError, ValueError):
        return False
    if manifest.get("fingerprint") != fingerprint(robot):
        return False
    for name, digest in manifest.get("files", {}).items():
        try:
            if hashlib.sha256((out_dir / name).read_bytes()).hexdigest() != digest:
                return False
        except OSError:
            return False
    return True


def metadata(robot: RobotDescription) -> dict:
    from .c_sim import NOISE_DOC, NOISE_STREAMS, loop_layouts, reference_layout
    from . import c_init
    from .plant import state_layout as plant_state

    nz, plant = state_count(robot.joints), plant_state(robot)
    return {
        "robot": robot.name,
        "source": display_source(robot.source),
        "source_sha256": robot.sha256,
        "fingerprint": fingerprint(robot),
        "generator": {"ftc_codegen": GENERATOR_VERSION, "sympy": version("sympy"),
                      "casadi": version("casadi")},
        "nq": robot.n,
        "nx": c_init.size(plant),
        "nz": nz,
        "gravity": list(robot.gravity),
        "plant": {"substeps": PLANT_SUBSTEPS, "state": plant,
                  "scheme": "Strang split: exact half-steps of the friction states (LuGre: bristles) around "
                            "an explicit-midpoint rigid-body step, zero-order-hold torque"},
        "joints": [{"name": j.name, "q_min": j.q_min, "q_max": j.q_max, "qd_max": j.qd_max,
                    "tau_max": j.tau_max,
                    "friction": {"model": j.friction.kind, "states": j.friction.states,
                                 "breakaway": j.friction.breakaway,
                                 "damping": j.friction.damping, **j.friction.values()}}
                   for j in robot.joints],
        "controller": controller_metadata(robot.n, nz),
        "sim": {"loops": loop_layouts(), "noise": NOISE_DOC, "noise_streams": NOISE_STREAMS,
                "references": reference_layout()},
    }


def controller_metadata(n: int, nz: int) -> dict:
    from . import c_init, control_laws, ftc_tick
    from .control_laws import param_count, param_layout, state_layout, state_names

    tick_params = ftc_tick.param_layout(n)
    tick_state = ftc_tick.state_layout(n, nz)
    law_state = state_layout(n, nz)
    return {"params": param_layout(n), "param_count": param_count(n),
            "state": state_names(), "state_size": c_init.size(law_state), "state_layout": law_state,
            "diag": control_laws.DIAG, "diag_size": len(control_laws.DIAG) * n,
            "tick": {"params": tick_params, "param_count": sum(e["size"] for e in tick_params),
                     "state": tick_state, "state_size": c_init.size(tick_state),
                     "diag": ftc_tick.DIAG, "diag_size": len(ftc_tick.DIAG) * n}}


def rigid_body_model(robot: RobotDescription, formulation: str | None = None):
    """The expanded Lagrangian up to LAGRANGE_MAX_JOINTS joints, the recursions above (as
    shared functions that the generated functions call: recursive.py)."""
    from .lagrange import derive_lagrange
    from .recursive import RecursiveModel

    formulation = formulation or ("lagrange" if robot.n <= LAGRANGE_MAX_JOINTS else "recursive")
    return derive_lagrange(robot) if formulation == "lagrange" else RecursiveModel(robot, calls=True)


def inlined(model):
    """The model with no calls, for the firmware tick: its cost per call is the figure that
    matters, and calling the shared M, C v + G and law recursions cost the Panda's tick 1,187
    instructions (11,962 -> 13,149, callgrind -O2) for 49.5 KiB less C; M alone 390 for 8.5 KiB."""
    return model.inlined() if hasattr(model, "inlined") else model


def build_programs(robot: RobotDescription, progress: Progress = None, formulation: str | None = None):
    """The derived model and laws as Programs, in the order they appear in the C file."""
    from . import control_laws, dynamics, ftc_tick, plant, uncertain_plant

    with stage(progress, f"rigid body ({robot.n} joints)"):
        model = rigid_body_model(robot, formulation)
    programs = {}
    builders = [
        ("mass_matrix", lambda: dynamics.mass_matrix(model)),
        ("coriolis_matrix", lambda: dynamics.coriolis_matrix(model)),
        ("gravity", lambda: dynamics.gravity(model)),
        ("energy", lambda: dynamics.energy(model)),
        ("friction", lambda: dynamics.friction(model)),
        ("forward_dynamics", lambda: dynamics.forward_dynamics(model)),
        ("plant_step", lambda: plant.plant_step(model, PLANT_SUBSTEPS)),
        ("controller_step", lambda: control_laws.controller_step(model)),
        ("error_dynamics", lambda: control_laws.error_dynamics(model, programs["forward_dynamics"])),
        ("ftc_tick", lambda: ftc_tick.ftc_tick(inlined(model))),
        ("steady_friction", lambda: dynamics.steady_friction(model)),
    ]
    if uncertain_plant.supported(model):
        builders.insert(7, ("uncertain_plant_step",
                            lambda: uncertain_plant.uncertain_plant_step(model, PLANT_SUBSTEPS)))
    for name, build in builders:
        with stage(progress, f"derive {name}"):
            programs[name] = build()
    return model, list(programs.values())


def check_size(robot: RobotDescription) -> None:
    if robot.n > MAX_JOINTS:
        raise RobotFileError(robot.source, None, f"{robot.n} joints: this generator handles at most "
                             f"{MAX_JOINTS} (generation time and C size grow like n^2 to n^3)")


# Two poses (joint i at 0.3 + 0.7 i, and at -1.1 + 0.45 i rad) that no real arm is special at:
# an inertia about a joint's axis that is 0 at both is 0 at every pose.
MOVED_INERTIA_POSES = ((0.3, 0.7), (-1.1, 0.45))


def check_moved_inertia(robot: RobotDescription) -> None:
    """Every joint must move some inertia: one whose links carry no mass off its axis and no
    inertia about it, and that has no armature, has M_ii = 0 at every pose, a singular M
    (the derivation would divide by zero).  Checked exactly, before the derivation."""
    from .chain import axis_inertias

    poses = [axis_inertias(robot.chain, [a + b * i for i in range(robot.n)]) for a, b in MOVED_INERTIA_POSES]
    for i, joint in enumerate(robot.joints):
        if joint.armature == 0 and all(pose[i] == 0 for pose in poses):
            where = f"joints[{i}] ({joint.name})" if robot.loaded_chain is None else f"joint {joint.name}"
            raise RobotFileError(f"{robot.source}: {where}", None, "moves no inertia (no mass off its axis and "
                                 "no inertia about it, in its link and beyond) and has no armature, so the mass "
                                 "matrix is singular: give the links their inertial data or the joint an armature")


def generate(robot_path: str | os.PathLike | RobotDescription, out_root: Path, force: bool = False,
             progress: Progress = None) -> tuple[Path, bool]:
    """Write generated/<name>/ for one robot (a file, or a loaded description); returns
    (folder, whether anything was done).  progress (if given) gets one line per stage."""
    robot = robot_path if isinstance(robot_path, RobotDescription) else load_robot(robot_path)
    robot_path = robot.source
    check_size(robot)
    out_dir = Path(out_root) / robot.name
    if not force and is_fresh(robot, out_dir):
        return out_dir, False
    check_moved_inertia(robot)
    if progress:
        progress(f"{robot_path}: generating {out_dir} ({robot.n} joints)")
    from .export import write_c
    from .lyapunov import prove

    model, programs = build_programs(robot, progress)
    meta = metadata(robot)
    with stage(progress, "Lyapunov proof"):
        meta["controller"]["lyapunov_proof"] = prove(model)     # raises: nothing is written
    write_c(out_dir, robot.name, programs, meta, progress)
    return out_dir, True
