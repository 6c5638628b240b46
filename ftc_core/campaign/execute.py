"""One batch of campaign runs -> result rows (see metrics.py for the columns).

A task is a list of run indices: each run is drawn from (seed, index), simulated with every
configuration of the campaign and its comparison twins, and reduced to one row per
configuration.  Only the rows travel back; the traces stay in the worker.  The robot (its
compiled C) and the gains are loaded once per process.
"""
from __future__ import annotations

import json
import threading
import time

import numpy as np

from .. import noise
from ..design import StaleModel, check_plant_period, gains_for_bandwidth, tick_params
from ..faults import fault_arrays
from ..scenario.running import paper_or
from ..robot import load as load_robot
from ..sensor_faults import sensor_arrays
from ..simulate import FtcResult, ftc_initial_state, run_ftc_loop
from ..trajectory import reference as reference_array
from . import metrics
from .draw import RunSpec, draw, reference_params
from .spec import Campaign, CampaignError, Config

_ROBOTS: dict = {}
_PARAMS: dict = {}
_C_TIME = threading.local()    # .seconds: CPU s this thread spent in <robot>_ftc_loop


def c_seconds() -> float:
    """CPU s this thread has spent in <robot>_ftc_loop (the robots of robot_for)."""
    return getattr(_C_TIME, "seconds", 0.0)


def robot_for(campaign: Campaign):
    """The campaign's robot, loaded once per process, its ftc_loop timed (c_seconds)."""
    if campaign.robot not in _ROBOTS:
        robot = load_robot(campaign.robot)
        loop = robot.ftc_loop

        def timed(io):
            start = time.thread_time()
            try:
                return loop(io)
            finally:
                _C_TIME.seconds = c_seconds() + time.thread_time() - start
        robot.ftc_loop = timed
        _ROBOTS[campaign.robot] = robot
    return _ROBOTS[campaign.robot]


def params_for(robot, campaign: Campaign, config: Config, **changes):
    """The tick parameters of a configuration (changes: flags of a comparison twin)."""
    flags = {"adapt_f": config.adapt_f, "adapt_rho": config.adapt_rho, "sensor_ftc": config.sensor_ftc,
             "friction_comp": config.friction_comp and campaign.friction} | changes
    key = (robot.name, config.bandwidth, config.threshold, config.paper_ftc, config.gamma_rho, campaign.dt,
           campaign.q_quantum, campaign.noise_std, tuple(sorted(flags.items())))
    if key not in _PARAMS:
        try:
            gains = gains_for_bandwidth(robot, np.array(config.bandwidth), dt=campaign.dt)
        except ValueError as error:
            raise CampaignError(f"{campaign.path}: configs ({config.label})", "bandwidth", str(error)) from None
        if campaign.friction:
            try:
                check_plant_period(robot, campaign.dt)
            except ValueError as error:
                field = "robot" if isinstance(error, StaleModel) else "dt"
                raise CampaignError(str(campaign.path), field, str(error)) from None
        controller = gains.with_(adapt_f=flags["adapt_f"], adapt_rho=flags["adapt_rho"],
                                 friction_comp=flags["friction_comp"],
                                 gamma_rho=config.gamma_rho if flags["adapt_rho"] else 0.0)
        threshold = None if config.threshold is None else np.array(config.threshold)
        _PARAMS[key] = tick_params(robot, controller, sensor_ftc=flags["sensor_ftc"], q_quantum=campaign.q_quantum,
                                   noise_std=campaign.noise_std, **paper_or(threshold, config.paper_ftc))
    return _PARAMS[key]


class Workspace:
    """A thread's reusable arrays for one robot and run length: each variant's whole-run outputs
    (run_ftc_loop's x, s, y, tau, diag), the inputs of a fault-free variant, and the tick
    parameter vectors.  A run's traces live here until the next run of the thread overwrites
    them (only its rows leave run_rows)."""

    VARIANTS = ("fault_free", "run", "off")

    def __init__(self, robot, steps: int):
        tick, n = robot.manifest["controller"]["tick"], robot.n
        self.out = {v: {"x": np.empty((steps + 1, robot.nx)), "s": np.empty((steps + 1, tick["state_size"])),
                        "y": np.empty((steps, 2 * n)), "tau": np.empty((steps, n)),
                        "diag": np.empty((steps, tick["diag_size"]))} for v in self.VARIANTS}
        self.clean_torque = np.zeros((steps, n))          # f_add and loe of a variant without actuator fault
        self.clean_sensors = sensor_arrays([], np.zeros(steps), n)
        self.vectors: dict = {}

    def vector(self, robot, params) -> np.ndarray:
        key = id(params)
        if key not in self.vectors:
            self.vectors[key] = (params, params.vector(robot.manifest["controller"]["tick"]["params"]))
        return self.vectors[key][1]


_WORKSPACES = threading.local()


def workspace(robot, steps: int) -> Workspace:
    """This thread's Workspace (a Dask worker may run several batches at once in threads)."""
    spaces = _WORKSPACES.__dict__.setdefault("spaces", {})
    if (robot.name, steps) not in spaces:
        spaces[(robot.name, steps)] = Workspace(robot, steps)
    return spaces[(robot.name, steps)]


def _loop(robot, campaign: Campaign, run: RunSpec, ws: Workspace, variant: str, params, shared: dict,
          k: int = 0, head=None, actuator=None, sensors=None, faults=(), sensor_faults=()):
    """One variant of a run in its workspace arrays: from tick 0, or from tick k of `head` (the
    fault-free variant, whose ticks before k it equals: the faults start at k and the loop is
    deterministic).  Returns an FtcResult over the workspace arrays; when k > 0, its rows
    before k are not this variant's (the metrics take them from `head`)."""
    out = ws.out[variant]
    f_add, loe = actuator if actuator is not None else (ws.clean_torque, ws.clean_torque)
    sensors = sensors if sensors is not None else ws.clean_sensors
    if k:
        if f_add[:k].any() or loe[:k].any() or sensors.offset[:k].any() or sensors.stuck[:k].any() \
                or sensors.invalid[:k].any() or (sensors.gain[:k] != 1).any():
            raise RuntimeError(f"run {run.index}: a fault before its onset tick {k}")
        out["x"][k], out["s"][k], out["y"][k - 1] = head.x[k], head.s[k], head.y[k - 1]
    else:
        out["x"][0], out["s"][0] = shared["x0"], shared["s0"]
    scale = run.mass_scale + run.inertia_scale + run.friction_scale
    run_ftc_loop(robot, k, dt=campaign.dt, friction=campaign.friction, q_quantum=campaign.q_quantum,
                 p=ws.vector(robot, params), plant_scale=None if all(x == 1.0 for x in scale) else scale,
                 ref=shared["ref"], f_add=f_add, loe=loe, noise=shared["noise"], sensors=sensors, **out)
    return FtcResult.of_loop(robot, params, shared["t"], shared["ref"], out["x"], out["s"], out["y"], out["tau"],
                             out["diag"], f_add, loe, faults, sensor_faults, shared["noise"])


def _quiet_before(res, k0: int) -> bool:
    """No encoder of any joint suspected before tick k0: sensor FTC on or off ran the same."""
    return not (res.state_block("cntp")[1:k0 + 1].any() or res.state_block("cntb")[1:k0 + 1].any())


def _shared_inputs(robot, campaign: Campaign, run: RunSpec) -> dict:
    """What every variant of a run reads: the reference, the encoder noise, the initial states."""
    n, steps = robot.n, campaign.steps
    t = campaign.dt * np.arange(steps + 1)
    ref = np.ascontiguousarray(reference_array(run.references, t))
    std = np.broadcast_to(np.asarray(campaign.noise_std, dtype=float), (2,))
    x0 = robot.state(ref[0, :n], ref[0, n:2 * n])
    return {"t": t, "ref": ref, "noise": robot.noise(run.noise_seed, noise.STREAM_ENCODERS, steps, np.repeat(std, n)),
            "x0": x0, "s0": ftc_initial_state(robot, x0)}


def run_rows(campaign: Campaign, run: RunSpec, robot) -> list[dict]:
    """Every configuration's row of one run.

    Per configuration the fault-free twin is simulated in full; the run and, for sensor
    faults, its FTC-off twin continue the twin from the onset, which is exact because the
    loop is deterministic and nothing differs before the onset (for the FTC-off twin: as long
    as no encoder was suspected before it, else it runs in full).  The actuator FTC-off twin
    (adapt_f, adapt_rho off) differs from t = 0 and runs in full.  The variants share the
    reference and the noise, and write into this thread's Workspace."""
    fault = run.fault(campaign)
    steps = campaign.steps
    t = campaign.dt * np.arange(steps)
    n = len(campaign.joint_names)
    ws = workspace(robot, steps)
    k0 = None if run.fault_free else int(np.searchsorted(t, run.onset - 1e-12))
    shared = _shared_inputs(robot, campaign, run)
    sensors = sensor_arrays([fault], t, n) if run.encoder is not None and fault is not None else ws.clean_sensors
    actuator = fault_arrays([fault], t, n) if fault is not None and run.encoder is None else None
    faults = {"faults": [fault]} if actuator is not None else {"sensor_faults": [fault]} if fault else {}
    rows = []
    for config in campaign.configs:
        c_start, cpu_start, wall_start = c_seconds(), time.thread_time(), time.perf_counter()
        params = params_for(robot, campaign, config)
        ff_res = _loop(robot, campaign, run, ws, "fault_free", params, shared)
        ff = metrics.Trace.of(ff_res)
        main, off = ff, None
        if not run.fault_free:
            main = metrics.Trace.of(_loop(robot, campaign, run, ws, "run", params, shared, k0, ff_res, actuator,
                                          sensors, **faults), start=k0, twin=ff)
            if run.encoder is not None:
                start = k0 if _quiet_before(ff_res, k0) else 0
                off_params = params_for(robot, campaign, config, sensor_ftc=False)
            else:
                start, off_params = 0, params_for(robot, campaign, config, adapt_f=False, adapt_rho=False)
            off = metrics.Trace.of(_loop(robot, campaign, run, ws, "off", off_params, shared, start, ff_res,
                                         actuator, sensors, **faults), start=start, twin=ff)
        row = _run_columns(campaign, run, config)
        bound = campaign.detection["diverged"]
        per_joint = metrics.joint_metrics(campaign, config, run, main, ff, off, k0, sensors, robot)
        row.update(diverged=metrics.diverged(main, ff, bound), diverged_no_ftc=metrics.diverged(off, ff, bound),
                   diverged_fault_free=metrics.diverged(ff, ff, bound),
                   healthy_latched=sum(m["healthy_latched"] for m in per_joint),
                   false_alarms=sum(m["false_alarms"] for m in per_joint), c_time=c_seconds() - c_start)
        for name, values in zip(campaign.joint_names, per_joint):
            row.update({f"{name}.{k}": v for k, v in values.items()})
        row.update(cpu_time=time.thread_time() - cpu_start, wall_time=time.perf_counter() - wall_start)
        rows.append(row)
    return rows


def _run_columns(campaign: Campaign, run: RunSpec, config: Config) -> dict:
    return {"run": run.index, "config": config.label, "fault_free": run.fault_free,
            "fault_class": run.fault_class,
            "joint": None if run.joint is None else campaign.joint_names[run.joint], "encoder": run.encoder,
            "onset": run.onset, "magnitude": run.magnitude, "fault_params": json.dumps(run.extra, sort_keys=True),
            "motion": run.motion, "references": json.dumps([reference_params(r) for r in run.references]),
            "noise_seed": run.noise_seed, "mass_scale": list(run.mass_scale),
            "inertia_scale": list(run.inertia_scale), "friction_scale": list(run.friction_scale)}


def run_batch(campaign: Campaign, seed: int, indices) -> list[dict]:
    """The rows of runs `indices` (a task: many runs, one C call per variant)."""
    robot = robot_for(campaign)
    for config in campaign.configs:       # gains designed (and their imports done) before any run is timed
        for changes in ({}, {"sensor_ftc": False}, {"adapt_f": False, "adapt_rho": False}):
            params_for(robot, campaign, config, **changes)
    rows = []
    for index in indices:
        rows += run_rows(campaign, draw(campaign, seed, int(index)), robot)
    return rows
