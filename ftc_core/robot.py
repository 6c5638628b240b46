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
    """Numpy front end to one robot's generated C (see its manifest.json for units).

    Every generated function is `functions[name](*inputs, out=None)`, in manifest order: one
    point, or k points in one C loop when input 0 has a leading axis.  The methods below are
    named shortcuts for the model and the plant.

    Parameters
    ----------
    folder : path
        A generated/<robot>/ folder (manifest.json and the C); compiled on first use.
    """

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
        self._rollout = self.c_function("plant_rollout")
        self._rollout.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_int, ctypes.c_double,
                                  ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        # work for the one-call loops: each calls its functions one after the other, so the
        # widest single function's work suffices
        widest = max(f["work"]["w"] for f in self.manifest["functions"].values())
        self._loop_iw = np.zeros(1 + max(f["work"]["iw"] for f in self.manifest["functions"].values()),
                                    dtype=np.int32)
        self._loop_w = np.zeros(widest + 1)
        self._closed_loop, self._ftc_loop = self.c_function("closed_loop"), self.c_function("ftc_loop")
        for loop in (self._closed_loop, self._ftc_loop):
            loop.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        # the states' start values, <robot>_init.c (void functions of pointers: manifest `init`)
        self._init = {}
        for short in self.manifest["init"]["functions"]:
            fn = self.c_function(short)
            fn.restype, fn.argtypes = None, [ctypes.c_void_p] * (3 if short == "ftc_tick_init" else 1)
            self._init[short] = fn

    def c_function(self, short: str):
        """The raw C function <robot>_<short> of the compiled library.

        Parameters
        ----------
        short : str
            The function's name without the robot prefix, e.g. "mass_matrix" or "ftc_loop".

        Returns
        -------
        ctypes function
            A new ctypes handle with restype int and no argtypes (set them to call it); the
            checked Python calls are `functions[short]`.
        """
        fn = self._lib[f"{self.name}_{short}"]
        fn.restype = ctypes.c_int
        return fn

    def noise(self, seed: int, stream: int, rows: int, std) -> np.ndarray:
        """Gaussian noise from the generated PRNG (ftc_core.noise): the same on every machine.

        Parameters
        ----------
        seed, stream : int
            The generator's seed and stream (ftc_core.noise names the streams).
        rows : int
            Rows of noise, one per tick.
        std : array_like
            Standard deviation per column.

        Returns
        -------
        ndarray, (rows, len(std))
            std[c] * z with z standard normal.
        """
        from .noise import normals

        return normals(self._lib, self.name, seed, stream, rows, std)

    def ftc_loop(self, io) -> int:
        """Run <robot>_ftc_loop on a filled io struct (ftc_core.simulate.simulate_ftc fills it).

        Parameters
        ----------
        io : ctypes.Structure
            An instance of ftc_core.simulate.io_struct(robot, "ftc_loop").

        Returns
        -------
        int
            The C function's status, 0 on success.
        """
        return self._ftc_loop(ctypes.byref(io), self._loop_iw.ctypes.data, self._loop_w.ctypes.data)

    def closed_loop(self, io) -> int:
        """Run <robot>_closed_loop on a filled io struct (ftc_core.simulate.simulate fills it).

        Parameters
        ----------
        io : ctypes.Structure
            An instance of ftc_core.simulate.io_struct(robot, "closed_loop").

        Returns
        -------
        int
            The C function's status, 0 on success.
        """
        return self._closed_loop(ctypes.byref(io), self._loop_iw.ctypes.data, self._loop_w.ctypes.data)

    def controller_init(self) -> np.ndarray:
        """controller_step's state before its first tick, from the generated
        <robot>_controller_init (the start values declared with the layout, manifest
        controller.state_layout).

        Returns
        -------
        ndarray, (NC,)
            xc = [z_hat, f_hat, rho_hat] at the start.
        """
        xc = np.empty(self.manifest["controller"]["state_size"])
        self._init["controller_init"](xc.ctypes.data)
        return xc

    def ftc_tick_init(self, y, qd=None) -> np.ndarray:
        """ftc_tick's state before its first tick, from the generated <robot>_ftc_tick_init
        (the start values declared with the layout, manifest controller.tick.state), as the
        firmware starts it.

        Parameters
        ----------
        y : array_like, (2n,)
            The first readings [primary, backup], rad (NaN/Inf are kept as read).
        qd : array_like, (n,), optional
            The measured joint velocities, rad/s; 0 if omitted (the arm at rest).

        Returns
        -------
        ndarray, (NS,)
            The tick state s.
        """
        y = np.ascontiguousarray(check_input("y", y, (2 * self.n,), finite=False))
        qd = None if qd is None else np.ascontiguousarray(check_input("qd", qd, (self.n,)))
        s = np.empty(self.manifest["controller"]["tick"]["state_size"])
        self._init["ftc_tick_init"](y.ctypes.data, None if qd is None else qd.ctypes.data, s.ctypes.data)
        return s

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, n={self.n}, joints={self.joint_names})"

    # --- the continuous model -------------------------------------------------------
    def mass_matrix(self, q):
        """The joint-space mass matrix M(q), armature included.

        Parameters
        ----------
        q : array_like, (n,) or (k, n)
            Joint angles, rad; k points give k results in one C call.

        Returns
        -------
        ndarray, (n, n) or (k, n, n)
            M in kg m^2.
        """
        return self.functions["mass_matrix"](q)

    def coriolis_matrix(self, q, qd):
        """The Coriolis matrix C(q, qd) of the Christoffel symbols (M' - 2C is skew-symmetric).

        Parameters
        ----------
        q : array_like, (n,) or (k, n)
            Joint angles, rad; k points give k results in one C call.
        qd : array_like, (n,) or (k, n)
            Joint velocities, rad/s.

        Returns
        -------
        ndarray, (n, n) or (k, n, n)
            C, with C qd the Coriolis and centrifugal torque in N m.
        """
        return self.functions["coriolis_matrix"](q, qd)

    def gravity(self, q):
        """The gravity torque G(q) = dP/dq.

        Parameters
        ----------
        q : array_like, (n,) or (k, n)
            Joint angles, rad; k points give k results in one C call.

        Returns
        -------
        ndarray, (n,) or (k, n)
            G in N m.
        """
        return self.functions["gravity"](q)

    def energy(self, q, qd, z=None):
        """The arm's energies.

        Parameters
        ----------
        q : array_like, (n,) or (k, n)
            Joint angles, rad; k points give k results in one C call.
        qd : array_like, (n,) or (k, n)
            Joint velocities, rad/s.
        z : array_like, (n,) or (k, n), optional
            LuGre bristle states, rad; zeros if omitted.

        Returns
        -------
        ndarray, (3,) or (k, 3)
            [kinetic, potential, bristle] energy in J.
        """
        return self.functions["energy"](q, qd, self._zeros if z is None else z)

    def friction(self, qd, z):
        """The LuGre friction of every joint.

        Parameters
        ----------
        qd : array_like, (n,) or (k, n)
            Joint velocities, rad/s.
        z : array_like, (n,) or (k, n)
            LuGre bristle states, rad.

        Returns
        -------
        z_dot : ndarray
            The bristle rate, rad/s.
        F : ndarray
            The friction torque, N m.
        """
        return self.functions["friction"](qd, z)

    def forward_dynamics(self, q, qd, tau, z, friction: bool | float = True):
        """The joint accelerations M^-1 (tau - C qd - G - F), by an LDL^T solve.

        Parameters
        ----------
        q : array_like, (n,) or (k, n)
            Joint angles, rad; k points give k results in one C call.
        qd : array_like, (n,) or (k, n)
            Joint velocities, rad/s.
        tau : array_like, (n,) or (k, n)
            Joint torques, N m.
        z : array_like, (n,) or (k, n)
            LuGre bristle states, rad.
        friction : bool or float, optional
            Whether LuGre friction acts (1) or not (0).

        Returns
        -------
        ndarray, (n,) or (k, n)
            qdd in rad/s^2.
        """
        return self.functions["forward_dynamics"](q, qd, tau, z, friction)

    # --- the discrete plant ---------------------------------------------------------
    def plant_step(self, x, tau, dt: float, friction: bool | float = True):
        """One servo period of the plant with the torque held (docs/dynamics.md, the plant step).

        Parameters
        ----------
        x : array_like, (nx,) or (k, nx)
            The state [q, qd, z].
        tau : array_like, (n,) or (k, n)
            Joint torques, N m, held over the period.
        dt : float
            The period, s.
        friction : bool or float, optional
            Whether LuGre friction acts.

        Returns
        -------
        ndarray, (nx,) or (k, nx)
            The state after dt.
        """
        return self.functions["plant_step"](x, tau, dt, friction)

    def rollout(self, x0, tau, dt: float, friction: bool | float = True) -> np.ndarray:
        """N plant steps in one C call.

        Parameters
        ----------
        x0 : array_like, (nx,)
            The start state [q, qd, z].
        tau : array_like, (N, n)
            The torque of each period, N m.
        dt : float
            The period, s (> 0).
        friction : bool or float, optional
            Whether LuGre friction acts.

        Returns
        -------
        ndarray, (N + 1, nx)
            The states x_0..x_N.
        """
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
        """The plant state from its parts.

        Parameters
        ----------
        q : array_like, (n,)
            Joint angles, rad.
        qd, z : array_like, (n,), optional
            Joint velocities (rad/s) and bristle states (rad); zeros if omitted.

        Returns
        -------
        ndarray, (nx,)
            x = [q, qd, z].
        """
        parts = [q, np.zeros(self.n) if qd is None else qd, np.zeros(self.n) if z is None else z]
        return np.concatenate([check_input(n, p, (self.n,)) for n, p in zip(("q", "qd", "z"), parts)])


def load(robot: str | Path = "ed7220c", generated=()) -> Robot:
    """A Robot from a generated folder, compiled on first use and cached.

    Parameters
    ----------
    robot : str or path, optional
        A path to a generated/<robot>/ folder, or a robot name looked up in the `generated`
        folders, then $FTC_GENERATED, then the built-in models (ftc_core.locate).
    generated : sequence of path, optional
        Folders to look in first.

    Returns
    -------
    Robot

    Raises
    ------
    FileNotFoundError
        No such model; the message says where it looked.
    """
    folder = locate.find_model(robot, generated)
    if folder is None:
        roots = ", ".join(str(r) for r in locate.model_roots(generated))
        raise FileNotFoundError(f"no generated model {str(robot)!r}: no {robot}/manifest.json in {roots} "
                                f"(generate one with `python -m codegen ROBOT.toml --out DIR`, then pass "
                                f"DIR/<name> or set ${locate.ENV_GENERATED}=DIR)")
    return Robot(folder)
