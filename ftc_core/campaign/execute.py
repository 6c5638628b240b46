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
from ..robot import load as load_robot
from ..sensor_faults import sensor_arrays
from ..simulate import simulate_ftc
from . import metrics
from .draw import RunSpec, draw, reference_params
from .spec import Campaign, CampaignError, Config

_ROBOTS: dict = {}
_PARAMS: dict = {}


def robot_for(campaign: Campaign):
    if campaign.robot not in _ROBOTS:
        _ROBOTS[campaign.robot] = load_robot(campaign.robot)
    return _ROBOTS[campaign.robot]


def params_for(robot, campaign: Campaign, config: Config, **changes):
    """The tick parameters of a configuration (changes: flags of a comparison twin)."""
    flags = {"adapt_f": config.adapt_f, "adapt_rho": config.adapt_rho, "sensor_ftc": config.sensor_ftc,
             "friction_comp": config.friction_comp and campaign.friction} | changes
    key = (robot.name, config.bandwidth, config.threshold, config.gamma_rho, campaign.dt, tuple(sorted(flags.items())))
    if key not in _PARAMS:
        try:
            gains = gains_for_bandwidth(robot, np.array(config.bandwidth), dt=campaign.dt)
        except ValueError as error:
            raise CampaignError(f"{campaign.path}: configs ({config.label}): field 'bandwidth': {error}") from None
        controller = gains.with_(adapt_f=flags["adapt_f"], adapt_rho=flags["adapt_rho"],
                                 friction_comp=flags["friction_comp"],
                                 gamma_rho=config.gamma_rho if flags["adapt_rho"] else 0.0)
        _PARAMS[key] = tick_params(robot, controller, threshold=np.array(config.threshold),
                                   sensor_ftc=flags["sensor_ftc"])
    return _PARAMS[key]


class _Clock:
    """Sums the wall time spent in the simulation calls."""

    def __init__(self):
        self.total = 0.0

    def __call__(self, fn, *args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            self.total += time.perf_counter() - start


def _simulate(clock, robot, campaign: Campaign, run: RunSpec, params, fault):
    actuator = [fault] if fault is not None and run.encoder is None else []
    sensor = [fault] if fault is not None and run.encoder is not None else []
    res = clock(simulate_ftc, robot, run.references, campaign.duration, params, dt=campaign.dt,
                faults=actuator, sensor_faults=sensor, friction=campaign.friction, q_quantum=campaign.q_quantum,
                noise_std=campaign.noise_std, seed=run.noise_seed)
    return metrics.Trace.of(res)


def run_rows(campaign: Campaign, run: RunSpec, robot) -> list[dict]:
    """Every configuration's row of one run."""
    if any(s != 1.0 for s in run.mass_scale + run.inertia_scale + run.friction_scale):
        raise CampaignError(f"{campaign.path}: model_error: this build has no plant with model error")
    fault = run.fault(campaign)
    steps = campaign.steps
    t = campaign.dt * np.arange(steps)
    n = len(campaign.joint_names)
    sensors = sensor_arrays([fault] if run.encoder is not None else [], t, n)
    k0 = None if run.fault_free else int(np.searchsorted(t, run.onset - 1e-12))
    rows = []
    for config in campaign.configs:
        clock = _Clock()
        params = params_for(robot, campaign, config)
        ff = _simulate(clock, robot, campaign, run, params, None)
        main, off = ff, None
        if not run.fault_free:
            main = _simulate(clock, robot, campaign, run, params, fault)
            changes = {"sensor_ftc": False} if run.encoder is not None else {"adapt_f": False, "adapt_rho": False}
            off = _simulate(clock, robot, campaign, run, params_for(robot, campaign, config, **changes), fault)
        row = _run_columns(campaign, run, config)
        bound = campaign.detection["diverged"]
        per_joint = [metrics.joint_metrics(campaign, config, run, j, main, ff, off, k0, sensors, robot)
                     for j in range(n)]
        row.update(diverged=metrics.diverged(main, bound), diverged_no_ftc=metrics.diverged(off, bound),
                   diverged_fault_free=metrics.diverged(ff, bound),
                   healthy_latched=sum(m["healthy_latched"] for m in per_joint),
                   false_alarms=sum(m["false_alarms"] for m in per_joint), c_time=clock.total)
        for name, values in zip(campaign.joint_names, per_joint):
            row.update({f"{name}.{k}": v for k, v in values.items()})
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
    rows = []
    for index in indices:
        rows += run_rows(campaign, draw(campaign, seed, int(index)), robot)
    return rows
