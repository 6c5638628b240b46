"""Closed-loop simulation in one call of the generated <robot>_closed_loop.

Per servo tick k (t_k = k dt): the encoder reads q_k (+ noise, quantised), the velocity
input is qd_k (+ noise), controller_step computes tau_k, actuator faults turn it into
(1 - rho_k) tau_k + f_k, and plant_step advances the arm by dt.  Everything in the loop
is the generated C; Python prepares the fault arrays and reads the results.  The C loop
also evaluates the references (ftc_core.trajectory's classes, passed as records: the
manifest's `sim.references`) and draws the noise from the seed (ftc_core.noise), tick by
tick, into arrays the result keeps.  The loops' io structs are built from their layout in
the manifest (`sim.loops`), declared once in codegen/c_sim.py.
"""
from __future__ import annotations

import ctypes
import threading
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from . import noise
from .controller import ControllerParams
from .design import check_plant_period
from .faults import ActuatorFault, fault_arrays, first_fault_time
from .trajectory import Hold, Sinusoid, SmoothMove, Waypoints
from .trajectory import reference as reference_array

_CTYPES = {"casadi_int": ctypes.c_int, "casadi_real": ctypes.c_double, "unsigned long long": ctypes.c_ulonglong}
_C_REFERENCES = {cls: cls.__name__ for cls in (Hold, SmoothMove, Sinusoid, Waypoints)}


def io_struct(robot, loop: str) -> type:
    """The ctypes Structure of <robot>_<loop>_io, from the manifest's layout (cached)."""
    cache = robot.__dict__.setdefault("_io_structs", {})
    if loop not in cache:
        fields = [(f["name"], ctypes.c_void_p if f["ctype"].endswith("*") else _CTYPES[f["ctype"]])
                  for f in robot.manifest["sim"]["loops"][loop]]
        cache[loop] = type(f"{robot.name}_{loop}_io", (ctypes.Structure,), {"_fields_": fields})
    return cache[loop]


def reference_records(robot, references) -> np.ndarray | None:
    """The references as the C loops' records (manifest `sim.references`), or None when one of
    them is not one of ftc_core.trajectory's classes (then Python evaluates them)."""
    kinds = {k["name"]: k for k in robot.manifest["sim"]["references"]["kinds"]}
    records = []
    for joint in references:
        kind = kinds.get(_C_REFERENCES.get(type(joint)))
        if kind is None:
            return None
        records.append(kind["code"])
        for field in kind["fields"]:
            value = len(joint.times) if field == "count" else getattr(joint, field)
            records.extend(value if isinstance(value, tuple) else (value,))
    return np.array(records, dtype=float)


def _reference_input(robot, references, t: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(ref, records): an array the loop writes the references into (row 0 filled here, for the
    initial state, by the loop's own evaluation: a 0-tick <robot>_closed_loop call) and their
    records; or ref evaluated here and None."""
    records = reference_records(robot, references)
    if records is None:
        return np.ascontiguousarray(reference_array(references, t)), None
    ref = np.empty((t.size, 3 * robot.n))
    _reference_start(robot, ref, records)
    return ref, records


def _reference_start(robot, ref: np.ndarray, records: np.ndarray) -> None:
    """ref[0], the references at t = 0, written by <robot>_closed_loop from the records in a call of
    0 ticks (it writes row `steps` of ref after its loop, and reads nothing else: every other field
    0 or NULL).  The raw C function is made once per robot (not the robot's closed_loop: a view of
    the robot that times or marks its loops, bench/loop_view.py, sees only the run's own call)."""
    fn = robot.__dict__.get("_reference_start")
    if fn is None:
        fn = robot.c_function("closed_loop")
        fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        robot.__dict__["_reference_start"] = fn
    io = io_struct(robot, "closed_loop")(ref=ref.ctypes.data, ref_spec=records.ctypes.data)
    status = fn(ctypes.byref(io), robot._loop_iw.ctypes.data, robot._loop_w.ctypes.data)
    if status:
        raise RuntimeError(f"{robot.name}_closed_loop returned an error ({status}) on the reference records")


_SCRATCH = threading.local()


def _scratch() -> dict:
    """This thread's scratch arrays for the sensor faults' inputs (sensor_arrays(scratch=)): the loop
    reads them during its call only, and a thread's runs follow one another (the C call releases
    the GIL, so threads running at once each have their own)."""
    if not hasattr(_SCRATCH, "arrays"):
        _SCRATCH.arrays = {}
    return _SCRATCH.arrays


_ZEROS: dict = {}           # shape -> a read-only array of zeros, shared by the runs (no faults, no noise)


def _zeros(shape: tuple) -> np.ndarray:
    """A read-only array of zeros of this shape, made once and shared (no fresh fill per run)."""
    if shape not in _ZEROS:
        if len(_ZEROS) >= 8:
            _ZEROS.clear()
        zeros = np.zeros(shape)
        zeros.setflags(write=False)
        _ZEROS[shape] = zeros
    return _ZEROS[shape]


def _fault_input(faults, t: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """fault_arrays(faults, t, n), C-contiguous float64; without faults both are one shared
    read-only array of zeros."""
    if not faults:
        return _zeros((t.size, n)), _zeros((t.size, n))
    return tuple(np.ascontiguousarray(a, dtype=float) for a in fault_arrays(faults, t, n))


def _noise_input(seed, rows: int, std: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """(noise, std): an array the loop draws the noise into and its per-column std, or zeros
    (shared, read-only) and None when every std is 0 (nothing is drawn, as ftc_core.noise.normals)."""
    noise.check_seed(seed)
    std = np.ascontiguousarray(std, dtype=float)
    if not std.any():
        return _zeros((rows, std.size)), None
    return np.empty((rows, std.size)), std


def _plant_scale(robot, scale):
    """None (the model's plant) or 3n finite positive factors, contiguous."""
    if scale is None:
        return None
    if "uncertain_plant_step" not in robot.functions:
        raise ValueError(f"argument 'plant_scale': {robot.name} has no uncertain_plant_step (its dynamics "
                         "are the recursive formulation, without per-link parts)")
    scale = np.ascontiguousarray(np.asarray(scale, dtype=float).reshape(-1))
    if scale.size != 3 * robot.n or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
        raise ValueError(f"argument 'plant_scale': expected {3 * robot.n} finite factors > 0, got {scale}")
    return scale


def _fill(struct: type, **values):
    """An io struct from named values (numpy arrays by address); every field must be given."""
    names = [name for name, _ in struct._fields_]
    if set(values) != set(names):
        raise TypeError(f"{struct.__name__}: fields {sorted(set(names) ^ set(values))} mismatch")
    return struct(*(values[k].ctypes.data if isinstance(values[k], np.ndarray) else values[k]
                    for k in names))


@dataclass
class SimulationResult:
    """Traces on the tick grid t (N + 1 samples for states, N for per-tick quantities)."""

    robot_name: str
    joint_names: tuple[str, ...]
    dt: float
    t: np.ndarray            # (N + 1,)
    x: np.ndarray            # (N + 1, NX) plant state [q, qd, z] (layout: x_layout)
    ref: np.ndarray          # (N + 1, 3n) [q_d, qd_d, qdd_d]
    xc: np.ndarray           # (N + 1, NC) controller state (layout: xc_layout)
    tau: np.ndarray          # (N, n) commanded torque
    fault_torque: np.ndarray  # (N, n) true additive fault (read-only zeros when the run had no faults)
    loe: np.ndarray          # (N, n) true loss of effectiveness (likewise)
    diag: np.ndarray         # (N, ND) diagnostics, n columns per name of diag_names
    faults: tuple[ActuatorFault, ...]
    params: ControllerParams
    xc_layout: list = None   # the manifest's controller.state_layout
    diag_names: list = None  # the manifest's controller.diag ([e1, e2, tau_demand, saturated])
    x_layout: list = None    # the manifest's plant.state

    @property
    def n(self) -> int:
        return len(self.joint_names)

    def x_block(self, name: str) -> np.ndarray:
        """(N + 1, size) one part of the plant state, by its name in x_layout (q, qd, z)."""
        entry = next(e for e in self.x_layout if e["name"] == name)
        return self.x[:, entry["offset"]:entry["offset"] + entry["size"]]

    @property
    def q(self):
        return self.x_block("q")

    @property
    def qd(self):
        return self.x_block("qd")

    @property
    def z(self):
        """The friction states (LuGre: bristle deflections), (N + 1, nz)."""
        return self.x_block("z")

    @property
    def q_d(self):
        return self.ref[:, :self.n]

    @property
    def error(self):
        """True tracking error q - q_d, (N + 1, n)."""
        return self.q - self.q_d

    def xc_block(self, name: str) -> np.ndarray:
        """(N + 1, size) one entry of the controller state, by its name in xc_layout."""
        entry = next(e for e in self.xc_layout if e["name"] == name)
        return self.xc[:, entry["offset"]:entry["offset"] + entry["size"]]

    @property
    def f_hat(self):
        return self.xc_block("f_hat")

    @property
    def rho_hat(self):
        return self.xc_block("rho_hat")

    def diag_block(self, name: str) -> np.ndarray:
        """(N, n) one diagnostic, by its name in diag_names."""
        k = self.diag_names.index(name)
        return self.diag[:, k * self.n:(k + 1) * self.n]

    @property
    def saturated(self):
        return self.diag_block("saturated") > 0.5

    @property
    def applied_torque(self):
        return (1 - self.loe) * self.tau + self.fault_torque

    def window(self, t_from: float, t_to: float = np.inf) -> np.ndarray:
        """Boolean mask of state samples with t_from <= t < t_to."""
        return (self.t >= t_from - 1e-12) & (self.t < t_to - 1e-12)

    def rms_error(self, t_from: float = 0.0, t_to: float = np.inf) -> np.ndarray:
        """Per-joint RMS of q - q_d over [t_from, t_to), rad."""
        e = self.error[self.window(t_from, t_to)]
        return np.sqrt(np.mean(e**2, axis=0))

    def first_fault_time(self) -> float:
        return first_fault_time(self.faults)

    def tolerable(self, hold: float = 0.1) -> np.ndarray:
        """Per joint: False if the torque stayed saturated for `hold` s or more (the fault
        exceeds the torque margin; the adaptation is frozen and tracking is lost)."""
        steps = max(1, int(round(hold / self.dt)))
        sat = self.saturated.astype(int)
        out = np.ones(self.n, dtype=bool)
        for j in range(self.n):
            run = np.convolve(sat[:, j], np.ones(steps, dtype=int), mode="valid")
            out[j] = not np.any(run >= steps)
        return out


def _check_run(robot, references, duration: float, dt: float, friction) -> None:
    if not (dt > 0 and np.isfinite(dt)):
        raise ValueError(f"argument 'dt': must be > 0, got {dt}")
    if friction:
        try:
            check_plant_period(robot, dt)
        except ValueError as error:
            raise ValueError(f"argument 'dt': {error}") from None
    if not (duration >= dt and np.isfinite(duration)):
        raise ValueError(f"argument 'duration': must be >= dt, got {duration}")
    if len(references) != robot.n:
        raise ValueError(f"argument 'references': {len(references)} given, robot has {robot.n} joints")


def simulate(robot, references: Sequence, duration: float, params: ControllerParams, *,
             dt: float = 1e-3, faults: Sequence[ActuatorFault] = (), friction: bool = True,
             q0=None, q_quantum: float = 0.0, q_noise_std: float = 0.0, v_noise_std: float = 0.0,
             seed: int = 0, plant_scale=None) -> SimulationResult:
    """The control law in closed loop with the plant, in one C call of <robot>_closed_loop.

    Per tick the encoder reads q (+ noise, quantised), the velocity input is qd (+ noise),
    controller_step computes tau, the actuator faults act, and plant_step advances the arm.

    Parameters
    ----------
    robot : Robot
        From ftc_core.load.
    references : sequence
        One trajectory per joint (ftc_core.trajectory: Hold, SmoothMove, Sinusoid, Waypoints,
        evaluated in the C loop; any other object with evaluate(t) is evaluated in numpy).
    duration : float
        Simulated time, s (at least dt).
    params : ControllerParams
        The law's gains and switches (ftc_core.design.gains_for_bandwidth).
    dt : float, optional
        The servo period, s.
    faults : sequence of ActuatorFault, optional
        Actuator faults (ftc_core.faults).
    friction : bool, optional
        LuGre friction in the plant.
    q0 : array_like, (n,), optional
        Start angles, rad; the reference's start if omitted.
    q_quantum : float, optional
        Encoder resolution, rad (0: ideal).
    q_noise_std, v_noise_std : float, optional
        Position (rad) and velocity (rad/s) noise, drawn in the C from `seed`.
    seed : int, optional
        The noise seed.
    plant_scale : array_like, (3n,), optional
        The plant's per-link [mass, inertia, friction] factors over the model's (see
        uncertain_plant_step); None: the plant is the model.

    Returns
    -------
    SimulationResult
        Traces on the tick grid: state, reference, controller state, torques, faults, diagnostics.
    """
    _check_run(robot, references, duration, dt, friction)
    n, steps = robot.n, int(round(duration / dt))
    t = dt * np.arange(steps + 1)
    ref, records = _reference_input(robot, references, t)
    f_add, loe = _fault_input(faults, t[:-1], n)
    q_noise, q_std = _noise_input(seed, steps, np.full(n, float(q_noise_std)))
    v_noise, v_std = _noise_input(seed, steps, np.full(n, float(v_noise_std)))
    x = np.empty((steps + 1, robot.nx))
    x[0] = robot.state(ref[0, :n] if q0 is None else q0, ref[0, n:2 * n])
    xc = np.empty((steps + 1, robot.manifest["controller"]["state_size"]))
    xc[0] = robot.controller_init()
    tau, diag = np.empty((steps, n)), np.empty((steps, robot.manifest["controller"]["diag_size"]))
    p = params.vector(robot.manifest["controller"]["params"])
    io = _fill(io_struct(robot, "closed_loop"), steps=steps, dt=dt, friction=float(friction),
               q_quantum=q_quantum, x0=x, xc0=xc, p=p, ref=ref, ref_spec=records, f_add=f_add, loe=loe,
               q_noise=q_noise, v_noise=v_noise, noise_seed=seed, q_noise_std=q_std, v_noise_std=v_std,
               plant_scale=_plant_scale(robot, plant_scale), x=x[1:], xc=xc[1:], tau=tau, diag=diag)
    if robot.closed_loop(io):
        raise RuntimeError(f"{robot.name}_closed_loop returned an error")
    return SimulationResult(robot.name, robot.joint_names, dt, t, x, ref, xc, tau, f_add, loe, diag,
                            tuple(faults), params, robot.manifest["controller"]["state_layout"],
                            list(robot.manifest["controller"]["diag"]), robot.manifest["plant"]["state"])


@dataclass
class FtcResult(SimulationResult):
    """A run of the firmware tick: adds the encoder readings and the tick's state and
    diagnostics ([Rp, Rb, etap, etab, D, active, failp, failb, e1, e2, tau_demand, saturated])."""

    y: np.ndarray = None        # (N, 2n) readings [primary, backup]
    s: np.ndarray = None        # (N + 1, NS) tick state
    state_layout: list = None
    diag_names: list = None     # the manifest's controller.tick.diag
    sensor_faults: tuple = ()
    encoder_noise: np.ndarray = None   # (N, 2n) the noise the loop added to each reading, rad (read-only 0: none)

    @classmethod
    def of_loop(cls, robot, params, t, ref, x, s, y, tau, diag, f_add, loe, faults=(), sensor_faults=(),
                encoder_noise=None) -> "FtcResult":
        """The result over the arrays run_ftc_loop filled (kept, not copied)."""
        tick = robot.manifest["controller"]["tick"]
        ctrl = robot.manifest["controller"]
        law = next(e["offset"] for e in tick["state"] if e["name"] == ctrl["state_layout"][0]["name"])
        return cls(robot.name, robot.joint_names, t[1] - t[0], t, x, ref, s[:, law:law + ctrl["state_size"]], tau,
                   f_add, loe, diag, tuple(faults), params.controller, ctrl["state_layout"],
                   x_layout=robot.manifest["plant"]["state"], y=y, s=s,
                   state_layout=tick["state"], diag_names=tick["diag"], sensor_faults=tuple(sensor_faults), encoder_noise=encoder_noise)

    def state_block(self, name: str) -> np.ndarray:
        entry = next(e for e in self.state_layout if e["name"] == name)
        return self.s[:, entry["offset"]:entry["offset"] + entry["size"]]

    @property
    def active_backup(self) -> np.ndarray:
        """(N, n) True where the backup encoder feeds back."""
        return self.diag_block("active") > 0.5

    def isolation_time(self, joint: int, encoder: str = "primary") -> float:
        """When the tick declared that encoder failed (inf: never)."""
        failed = self.diag_block("failp" if encoder == "primary" else "failb")[:, joint] > 0.5
        return float(self.t[np.argmax(failed)]) if failed.any() else np.inf

    def velocity_estimate(self) -> np.ndarray:
        """(N + 1, n) the velocity the controller used (active observer's)."""
        qp, qb = self.state_block("q2p"), self.state_block("q2b")
        active = np.vstack([np.zeros((1, self.n), bool), self.active_backup])
        return np.where(active, qb, qp)


def simulate_ftc(robot, references: Sequence, duration: float, params, *, dt: float = 1e-3,
                 faults: Sequence[ActuatorFault] = (), sensor_faults: Sequence = (),
                 friction: bool = True, q0=None, q_quantum: float = 0.0, noise_std=0.0,
                 seed: int = 0, plant_scale=None, start: tuple | None = None) -> FtcResult:
    """The firmware tick in closed loop with the plant, in one C call of <robot>_ftc_loop:
    two encoders per joint, observers, isolation, switching and the law.

    Parameters
    ----------
    robot : Robot
        From ftc_core.load.
    references : sequence
        One trajectory per joint, as in `simulate`.
    duration : float
        Simulated time, s (at least dt).
    params : TickParams
        The tick's parameters (ftc_core.design.tick_params).
    dt : float, optional
        The servo period, s.
    faults : sequence of ActuatorFault, optional
        Actuator faults (ftc_core.faults).
    sensor_faults : sequence of SensorFault, optional
        Encoder faults (ftc_core.sensor_faults).
    friction : bool, optional
        LuGre friction in the plant.
    q0 : array_like, (n,), optional
        Start angles, rad; the reference's start if omitted.
    q_quantum : float, optional
        Encoder resolution, rad (0: ideal).
    noise_std : float or (2,) array_like, optional
        Encoder noise, rad: one for both encoders, or [primary, backup].
    seed : int, optional
        The noise seed.
    plant_scale : array_like, (3n,), optional
        As in `simulate`.
    start : (FtcResult, int), optional
        (result, k): continue `result`, a run of the same references, duration, friction, plant
        and parameters, from its tick k.  Ticks 0..k-1 are copied from it and only k.. are
        simulated, with its reference and encoder noise (seed and noise_std are not used).  The
        loop is deterministic, so this equals the whole run when the faults agree before tick k
        (checked); a campaign simulates the fault-free run once and each faulty variant from
        its onset.

    Returns
    -------
    FtcResult
        The traces of `simulate`, plus the readings and the tick's state and diagnostics.
    """
    from .sensor_faults import sensor_arrays

    _check_run(robot, references, duration, dt, friction)
    n, steps = robot.n, int(round(duration / dt))
    tick = robot.manifest["controller"]["tick"]
    t = dt * np.arange(steps + 1)
    head, k0 = start if start is not None else (None, 0)
    if head is not None and not (isinstance(k0, (int, np.integer)) and 0 <= k0 < steps
                                 and head.tau.shape[0] == steps):
        raise ValueError(f"argument 'start': tick {k0!r} of a run of {head.tau.shape[0]} ticks, "
                         f"need 0 <= k < {steps}")
    ref, records = (head.ref, None) if head is not None else _reference_input(robot, references, t)
    f_add, loe = _fault_input(faults, t[:-1], n)
    sensors = sensor_arrays(sensor_faults, t[:-1], n, scratch=_scratch())    # read by the C call only
    std = np.broadcast_to(np.asarray(noise_std, dtype=float), (2,))
    encoder_noise, drawn_std = (head.encoder_noise, None) if head is not None else \
        _noise_input(seed, steps, np.repeat(std, n))
    x = np.empty((steps + 1, robot.nx))
    x[0] = robot.state(ref[0, :n] if q0 is None else q0, ref[0, n:2 * n])
    s = np.empty((steps + 1, tick["state_size"]))
    s[0] = ftc_initial_state(robot, x[0])
    y, tau = np.empty((steps, 2 * n)), np.empty((steps, n))
    diag = np.empty((steps, tick["diag_size"]))
    p = params.vector(tick["params"])
    if head is not None:
        _continue(head, k0, sensor_arrays(head.sensor_faults, t[:k0], n), f_add, loe, sensors, x, s, y, tau, diag)
    run_ftc_loop(robot, k0, dt=dt, friction=friction, q_quantum=q_quantum, p=p, plant_scale=plant_scale, ref=ref,
                 f_add=f_add, loe=loe, noise=encoder_noise, sensors=sensors, x=x, s=s, y=y, tau=tau, diag=diag,
                 ref_spec=records, noise_seed=seed, noise_std=drawn_std)
    return FtcResult.of_loop(robot, params, t, ref, x, s, y, tau, diag, f_add, loe, faults, sensor_faults,
                             encoder_noise)


def _continue(head: FtcResult, k: int, head_sensors, f_add, loe, sensors, x, s, y, tau, diag) -> None:
    """Copy ticks 0..k-1 of `head` into the output arrays, after checking that its faults
    equal these before tick k."""
    mine = (f_add, loe, sensors.gain, sensors.offset, sensors.stuck, sensors.invalid)
    theirs = (head.fault_torque, head.loe, head_sensors.gain, head_sensors.offset, head_sensors.stuck,
              head_sensors.invalid)
    for name, a, b in zip(("f_add", "loe", "gain", "offset", "stuck", "invalid"), mine, theirs):
        if not np.array_equal(a[:k], b[:k]):
            raise ValueError(f"argument 'start': the faults differ before tick {k} ({name})")
    x[:k + 1], s[:k + 1] = head.x[:k + 1], head.s[:k + 1]
    y[:k], tau[:k], diag[:k] = head.y[:k], head.tau[:k], head.diag[:k]


def ftc_initial_state(robot, x0: np.ndarray) -> np.ndarray:
    """The tick's state before tick 0 for the plant state x0: <robot>_ftc_tick_init (the start
    values declared with the layout in codegen/ftc_tick.py) with both encoders reading the true
    angle and the true velocity measured."""
    n = robot.n
    return robot.ftc_tick_init(np.concatenate([x0[:n], x0[:n]]), x0[n:2 * n])


def run_ftc_loop(robot, k: int, *, dt: float, friction: bool, q_quantum: float, p: np.ndarray, plant_scale,
                 ref, f_add, loe, noise, sensors, x, s, y, tau, diag, ref_spec=None, noise_seed: int = 0,
                 noise_std=None) -> None:
    """Ticks k.. of <robot>_ftc_loop on whole-run arrays (N ticks: ref, x, s N + 1 rows; the rest
    N): starts from x[k], s[k] and, when k > 0, the readings y[k - 1]; writes x[k + 1:], s[k + 1:],
    y[k:], tau[k:] and diag[k:].  Every array C-contiguous float64 (p: the tick's parameter vector,
    TickParams.vector; sensors: a SensorArrays).  From tick 0 the loop can fill two of its inputs
    itself: with ref_spec (reference_records) it writes the references into ref, and with
    noise_std (2n, not all 0) it draws the noise of noise_seed into noise."""
    if k and (ref_spec is not None or noise_std is not None):
        raise ValueError("run_ftc_loop: the loop draws the reference and noise only from tick 0")
    io = _fill(io_struct(robot, "ftc_loop"), steps=tau.shape[0] - k, dt=dt, friction=float(friction),
               q_quantum=q_quantum, x0=x[k], s0=s[k], p=p, ref=ref[k:], ref_spec=ref_spec, f_add=f_add[k:],
               loe=loe[k:], noise=noise[k:], noise_seed=noise_seed, noise_std=noise_std, gain=sensors.gain[k:],
               offset=sensors.offset[k:], stuck=sensors.stuck[k:],
               invalid=sensors.invalid[k:], y0=y[k - 1] if k else None,
               plant_scale=_plant_scale(robot, plant_scale), x=x[k + 1:], s=s[k + 1:], y=y[k:], tau=tau[k:],
               diag=diag[k:])
    if robot.ftc_loop(io):
        raise RuntimeError(f"{robot.name}_ftc_loop returned an error")
