"""A generated robot model, loaded from generated/<name>/ and called as numpy functions."""
from __future__ import annotations

import ctypes
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import extension, locate
from .build import shared_library
from .cfunction import check_input


@dataclass(frozen=True)
class JointLimits:
    q_min: np.ndarray
    q_max: np.ndarray
    qd_max: np.ndarray
    tau_max: np.ndarray


class Robot:
    """Numpy front end to one robot's generated C (see its manifest.json for units)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.manifest = json.loads((self.folder / "manifest.json").read_text())
        self.name: str = self.manifest["robot"]
        self.n: int = self.manifest["nq"]
        self.nx: int = self.manifest["nx"]
        joints = self.manifest["joints"]
        self.joint_names: tuple[str, ...] = tuple(j["name"] for j in joints)
        self.limits = JointLimits(*(np.array([j[k] for j in joints])
                                    for k in ("q_min", "q_max", "qd_max", "tau_max")))
        library = shared_library(self.folder)
        self._lib = ctypes.CDLL(str(library))
        # {name without the robot prefix: function}, called as f(*inputs, out=None) (one point,
        # or k points when input 0 has a leading axis) and f.batch(...); see ftc_core/extension.c
        self.functions = extension.load(library, self.name).functions
        self._zeros = np.zeros(self.n)
        self._zeros.flags.writeable = False
        self._rollout = self._lib[f"{self.name}_plant_rollout"]
        self._rollout.restype = ctypes.c_int
        self._rollout.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_double,
                                  ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        # work for the one-call loops: each calls its functions one after the other, so the
        # widest single function's work suffices
        widest = max(f["work"]["w"] for f in self.manifest["functions"].values())
        self._loop_iw = np.zeros(1 + max(f["work"]["iw"] for f in self.manifest["functions"].values()),
                                    dtype=np.int32)
        self._loop_w = np.zeros(widest + 1)
        if hasattr(self._lib, f"{self.name}_closed_loop"):
            self._closed_loop = self._lib[f"{self.name}_closed_loop"]
            self._closed_loop.restype = ctypes.c_int
            self._closed_loop.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        if hasattr(self._lib, f"{self.name}_ftc_loop"):
            self._ftc_loop = self._lib[f"{self.name}_ftc_loop"]
            self._ftc_loop.restype = ctypes.c_int
            self._ftc_loop.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]

    def noise(self, seed: int, stream: int, rows: int, std) -> np.ndarray:
        """(rows, len(std)) Gaussian noise std[c] * z from the generated PRNG (ftc_core.noise)."""
        from .noise import normals

        return normals(self._lib, self.name, seed, stream, rows, std)

    def ftc_loop(self, io) -> int:
        """Run <robot>_ftc_loop on a filled io struct (see ftc_core.simulate.simulate_ftc)."""
        return self._ftc_loop(ctypes.byref(io), self._loop_iw.ctypes.data, self._loop_w.ctypes.data)

    def closed_loop(self, io) -> int:
        """Run <robot>_closed_loop on a filled io struct (see ftc_core.simulate)."""
        return self._closed_loop(ctypes.byref(io), self._loop_iw.ctypes.data, self._loop_w.ctypes.data)

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, joints={self.joint_names})"

    # --- the continuous model -------------------------------------------------------
    def mass_matrix(self, q):
        """M(q), (n, n); q of shape (k, n) gives (k, n, n)."""
        return self.functions["mass_matrix"](q)

    def coriolis_matrix(self, q, qd):
        return self.functions["coriolis_matrix"](q, qd)

    def gravity(self, q):
        return self.functions["gravity"](q)

    def energy(self, q, qd, z=None):
        """[kinetic, potential, bristle] energy in J."""
        return self.functions["energy"](q, qd, self._zeros if z is None else z)

    def friction(self, qd, z):
        """(z', F): LuGre bristle rate and friction torque."""
        return self.functions["friction"](qd, z)

    def forward_dynamics(self, q, qd, tau, z, friction: bool | float = True):
        return self.functions["forward_dynamics"](q, qd, tau, z, friction)

    # --- the discrete plant ---------------------------------------------------------
    def plant_step(self, x, tau, dt: float, friction: bool | float = True):
        """x after one period dt with tau held (x = [q, qd, z])."""
        return self.functions["plant_step"](x, tau, dt, friction)

    def rollout(self, x0, tau, dt: float, friction: bool | float = True) -> np.ndarray:
        """States x_0..x_N under torques tau (N, n), in one C call; returns (N + 1, nx)."""
        x0 = check_input("x0", x0, (self.nx,))
        tau = np.ascontiguousarray(check_input("tau", tau, (self.n,), batch=True))
        dt = float(check_input("dt", dt, (1,))[0])
        if dt <= 0:
            raise ValueError(f"argument 'dt': must be > 0, got {dt}")
        traj = np.empty((tau.shape[0] + 1, self.nx))
        traj[0] = x0
        x0 = np.ascontiguousarray(x0)
        if self._rollout(x0.ctypes.data, tau.ctypes.data, tau.shape[0], dt, float(friction),
                         traj[1:].ctypes.data, self._loop_iw.ctypes.data,
                         self._loop_w.ctypes.data):
            raise RuntimeError(f"{self.name}_plant_rollout returned an error")
        return traj

    def state(self, q, qd=None, z=None) -> np.ndarray:
        """x = [q, qd, z] from its parts (zeros where omitted)."""
        parts = [q, np.zeros(self.n) if qd is None else qd, np.zeros(self.n) if z is None else z]
        return np.concatenate([check_input(n, p, (self.n,)) for n, p in zip(("q", "qd", "z"), parts)])


def load(robot: str | Path = "ed7220c", generated=()) -> Robot:
    """A Robot from a generated folder: a path to one, or a robot name looked up in the
    `generated` folders, then $FTC_GENERATED, then the built-in models (see ftc_core.locate)."""
    folder = locate.find_model(robot, generated)
    if folder is None:
        roots = ", ".join(str(r) for r in locate.model_roots(generated))
        raise FileNotFoundError(f"no generated model {str(robot)!r}: no {robot}/manifest.json in {roots} "
                                f"(generate one with `python -m codegen ROBOT.toml --out DIR`, then pass "
                                f"DIR/<name> or set ${locate.ENV_GENERATED}=DIR)")
    return Robot(folder)
