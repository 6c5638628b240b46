"""One batch of campaign runs -> result rows (see metrics.py for the columns).

A task is a list of run indices: each run is drawn from (seed, index), simulated with every
configuration of the campaign and its comparison twins, and reduced to one row per
configuration.  Only the rows travel back; the traces stay in the worker.  The robot (its
compiled C) and the gains are loaded once per process.
"""
from __future__ import annotations

import json
import time

import numpy as np

from ..design import gains_for_bandwidth, tick_params
from ..scenario.running import paper_or
from ..robot import load as load_robot
from ..sensor_faults import sensor_arrays
from ..simulate import simulate_ftc
from . import metrics
from .draw import RunSpec, draw, reference_params
from .spec import Campaign, CampaignError, Config

_ROBOTS: dict = {}
_PARAMS: dict = {}
C_TIME = [0.0]            # CPU s spent in <robot>_ftc_loop by this process


def robot_for(campaign: Campaign):
    """The campaign's robot, loaded once per process, its ftc_loop timed (C_TIME)."""
    if campaign.robot not in _ROBOTS:
        robot = load_robot(campaign.robot)
        loop = robot.ftc_loop

        def timed(io):
            start = time.process_time()
            try:
                return loop(io)
            finally:
                C_TIME[0] += time.process_time() - start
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
        controller = gains.with_(adapt_f=flags["adapt_f"], adapt_rho=flags["adapt_rho"],
                                 friction_comp=flags["friction_comp"],
                                 gamma_rho=config.gamma_rho if flags["adapt_rho"] else 0.0)
        threshold = None if config.threshold is None else np.array(config.threshold)
        _PARAMS[key] = tick_params(robot, controller, sensor_ftc=flags["sensor_ftc"], q_quantum=campaign.q_quantum,
                                   noise_std=campaign.noise_std, **paper_or(threshold, config.paper_ftc))
    return _PARAMS[key]


def _simulate(robot, campaign: Campaign, run: RunSpec, params, fault, start=None):
    actuator = [fault] if fault is not None and run.encoder is None else []
    sensor = [fault] if fault is not None and run.encoder is not None else []
    scale = run.mass_scale + run.inertia_scale + run.friction_scale
    return simulate_ftc(robot, run.references, campaign.duration, params, dt=campaign.dt,
                 faults=actuator, sensor_faults=sensor, friction=campaign.friction, q_quantum=campaign.q_quantum,
                 noise_std=campaign.noise_std, seed=run.noise_seed,
                 plant_scale=None if all(x == 1.0 for x in scale) else scale, start=start)


def _quiet_before(res, k0: int) -> bool:
    """No encoder of any joint suspected before tick k0: sensor FTC on or off ran the same."""
    return not (res.state_block("cntp")[1:k0 + 1].any() or res.state_block("cntb")[1:k0 + 1].any())


def run_rows(campaign: Campaign, run: RunSpec, robot) -> list[dict]:
    """Every configuration's row of one run.

    Per configuration the fault-free twin is simulated in full; the run and, for sensor
    faults, its FTC-off twin continue the twin from the onset (simulate_ftc's `start`), which
    is exact because the loop is deterministic and nothing differs before the onset (for the
    FTC-off twin: as long as no encoder was suspected before it, else it runs in full).  The
    actuator FTC-off twin (adapt_f, adapt_rho off) differs from t = 0 and runs in full."""
    fault = run.fault(campaign)
    steps = campaign.steps
    t = campaign.dt * np.arange(steps)
    n = len(campaign.joint_names)
    sensors = sensor_arrays([fault] if run.encoder is not None else [], t, n)
    k0 = None if run.fault_free else int(np.searchsorted(t, run.onset - 1e-12))
    rows = []
    for config in campaign.configs:
        c_start, cpu_start, wall_start = C_TIME[0], time.process_time(), time.perf_counter()
        params = params_for(robot, campaign, config)
        ff_res = _simulate(robot, campaign, run, params, None)
        ff = metrics.Trace.of(ff_res)
        main, off = ff, None
        if not run.fault_free:
            main = metrics.Trace.of(_simulate(robot, campaign, run, params, fault, start=(ff_res, k0)))
            if run.encoder is not None:
                snapshot = (ff_res, k0) if _quiet_before(ff_res, k0) else None
                off_params = params_for(robot, campaign, config, sensor_ftc=False)
            else:
                snapshot, off_params = None, params_for(robot, campaign, config, adapt_f=False, adapt_rho=False)
            off = metrics.Trace.of(_simulate(robot, campaign, run, off_params, fault, start=snapshot))
        row = _run_columns(campaign, run, config)
        bound = campaign.detection["diverged"]
        per_joint = metrics.joint_metrics(campaign, config, run, main, ff, off, k0, sensors, robot)
        row.update(diverged=metrics.diverged(main, bound), diverged_no_ftc=metrics.diverged(off, bound),
                   diverged_fault_free=metrics.diverged(ff, bound),
                   healthy_latched=sum(m["healthy_latched"] for m in per_joint),
                   false_alarms=sum(m["false_alarms"] for m in per_joint), c_time=C_TIME[0] - c_start)
        for name, values in zip(campaign.joint_names, per_joint):
            row.update({f"{name}.{k}": v for k, v in values.items()})
        row.update(cpu_time=time.process_time() - cpu_start, wall_time=time.perf_counter() - wall_start)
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
