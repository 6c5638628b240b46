"""Running a scenario: every variant through the generated C, and the check for divergence.

loop = "tick" runs the firmware tick <robot>_ftc_tick through simulate_ftc (two encoders per
joint, observer velocity, isolation and switching, adaptive backstepping: the C the firmware
runs); loop = "controller" runs simulate (<robot>_closed_loop: the control law fed the
measured position and velocity, no observer, as in the paper's actuator FTC, its Fig 7).

A run diverges at the first tick whose state is not finite or whose joint angle is more than
DIVERGENCE_MARGIN past a joint limit (there are no end stops in the model: an arm that far
out has lost control); its metrics are then not computed (see metrics.json's `diverged`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .schema import Scenario, ScenarioError, display
from .variants import Variant

DIVERGENCE_MARGIN = math.pi      # rad past q_min or q_max: half a turn beyond the range


@dataclass
class Run:
    variant: Variant
    result: object       # FtcResult (loop "tick") or SimulationResult (loop "controller")
    wall_time: float
    diverged: dict | None = None   # {"time", "joint", "reason"} of the first bad tick
    params: object = None          # TickParams (loop "tick") or ControllerParams it ran with


_ROBOTS: dict = {}
_GAINS: dict = {}


def robot_for(scenario: Scenario):
    """The scenario's robot, loaded (compiled) once per process."""
    from ..robot import load as load_robot

    if scenario.model not in _ROBOTS:
        _ROBOTS[scenario.model] = load_robot(scenario.model)
    return _ROBOTS[scenario.model]


def controller_gains(robot, scenario: Scenario):
    """gains_for_bandwidth(robot, bandwidth, dt), once per robot, bandwidth and period."""
    from ..design import StaleModel, check_plant_period, gains_for_bandwidth

    key = (robot.name, tuple(scenario.bandwidth), scenario.dt)
    if key not in _GAINS:
        try:
            _GAINS[key] = gains_for_bandwidth(robot, scenario.bandwidth, dt=scenario.dt)
        except ValueError as error:
            raise ScenarioError(f"{display(scenario.path)}: controller", "bandwidth", str(error)) from None
        try:
            check_plant_period(robot, scenario.dt)
        except ValueError as error:
            field = "robot" if isinstance(error, StaleModel) else "dt"
            raise ScenarioError(display(scenario.path), field, str(error)) from None
    return _GAINS[key]


def divergence(result, joints, q_min, q_max) -> dict | None:
    """The first tick with a non-finite state or a joint beyond its range by DIVERGENCE_MARGIN."""
    x, q = result.x, result.q
    lo, hi = q_min - DIVERGENCE_MARGIN, q_max + DIVERGENCE_MARGIN
    nonfinite = ~np.isfinite(x).all(axis=1)
    outside = (q < lo) | (q > hi)
    bad = nonfinite | outside.any(axis=1)
    if not bad.any():
        return None
    k = int(np.argmax(bad))
    if nonfinite[k]:
        j = int(np.flatnonzero(~np.isfinite(x[k]))[0] % q.shape[1])     # x = [q, qd, ...], n per block
        reason = "the state is not finite"
    else:
        j = int(np.argmax(outside[k]))
        reason = (f"q = {q[k, j]:.3g} rad, more than {DIVERGENCE_MARGIN:.3g} rad outside "
                  f"[{q_min[j]:g}, {q_max[j]:g}]")
    return {"time": float(result.t[k]), "joint": joints[j], "reason": reason}


def paper_or(threshold, paper: bool) -> dict:
    """design.tick_params' observer and threshold: the paper's super-twisting observers and
    0.22 rad, or the linear observers with the scenario's (None: derived) thresholds."""
    from .schema import PAPER_THRESHOLD

    if paper:
        return {"observer": "super_twisting", "threshold": PAPER_THRESHOLD if threshold is None else threshold}
    return {"observer": "linear", "threshold": threshold}


def run_variant(robot, scenario: Scenario, variant: Variant) -> Run:
    from ..design import tick_params
    from ..simulate import simulate, simulate_ftc

    flags, s = variant.flags, scenario.sensing
    controller = controller_gains(robot, scenario).with_(
        adapt_f=flags["adapt_f"], adapt_rho=flags["adapt_rho"], friction_comp=flags["friction_comp"],
        gamma_rho=scenario.gamma_rho if flags["adapt_rho"] else 0.0)
    actuator = [f.model for f in variant.faults if not f.is_sensor]
    start = time.perf_counter()
    if variant.loop == "tick":
        params = tick_params(robot, controller, sensor_ftc=flags["sensor_ftc"], q_quantum=s["q_quantum"],
                             noise_std=s["noise_std"], **paper_or(scenario.threshold, flags["paper_ftc"]))
        result = simulate_ftc(robot, scenario.references, scenario.duration, params, dt=scenario.dt,
                              faults=actuator, sensor_faults=[f.model for f in variant.faults if f.is_sensor],
                              friction=variant.friction, q_quantum=s["q_quantum"], noise_std=s["noise_std"],
                              seed=s["seed"])
    else:
        params = controller
        result = simulate(robot, scenario.references, scenario.duration, controller, dt=scenario.dt,
                          faults=actuator, friction=variant.friction, q_quantum=s["q_quantum"],
                          q_noise_std=s["noise_std"], v_noise_std=s["velocity_noise_std"], seed=s["seed"])
    wall = time.perf_counter() - start
    limits = robot.limits
    return Run(variant, result, wall, divergence(result, scenario.joints, limits.q_min, limits.q_max), params)


def run(scenario: Scenario, progress: Callable[[str], None] | None = None, robot=None) -> list[Run]:
    """Simulate every variant of a scenario.

    Parameters
    ----------
    scenario : Scenario
        From `load`.
    progress : callable, optional
        Gets one line of text per finished variant.
    robot : Robot, optional
        The scenario's robot, already loaded (else robot_for(scenario) loads it).

    Returns
    -------
    list of Run
        One per variant, in the file's order.
    """
    robot = robot or robot_for(scenario)
    if tuple(robot.joint_names) != scenario.joints:
        raise ScenarioError(display(scenario.path), "robot", f"{robot.name!r} has other joints")
    runs = []
    for k, variant in enumerate(scenario.variants, 1):
        runs.append(run_variant(robot, scenario, variant))
        if progress:
            bad = runs[-1].diverged
            state = f"DIVERGED at {bad['time']:g} s ({bad['joint']}: {bad['reason']})" if bad else "done"
            progress(f"[{scenario.name}] variant {k}/{len(scenario.variants)} '{variant.label}' "
                     f"({variant.loop}, {scenario.duration:g} s simulated): {state}, {runs[-1].wall_time:.2f} s")
    return runs
