"""Two faults in one run, which `ftc campaign` (one fault a run) never draws: a sensor fault
first, then an abrupt actuator fault on a moment the tick is already suspicious or holding a
latent fault (issue 12: "the software will be run on cases you never saw").

Run i takes campaign draw i's motion, noise and plant (`--campaign`, default make campaign's),
and adds, from numpy's Philox generator on SeedSequence(--seed, spawn_key=(i,)):
  - a sensor fault at t1 in [1.5, 4] s: a drift of 0.005-0.2 rad/s (random sign) or a stuck
    reading, equally often, on either encoder of any joint;
  - an abrupt actuator fault at t2 in [t1 + 0.5, 8] s of 5-60 % of tau_max (random sign) on any
    joint.
With --actuator-first the same draws swap their onsets: the actuator fault at t1, the sensor
fault at t2.
Each run is simulated with the shipped tick (sensor FTC and f_hat on) and with sensor FTC off
(f_hat on, the primary in the loop), as the campaign's sensor-FTC-off twin.  It prints the runs
in which FTC latched an encoder that was not faulty, diverged (true error > 0.5 rad) where sensor
FTC off did not, or left the actuator-faulted joint's RMS error from the actuator fault on more
than twice the one without sensor FTC; then the counts and the ratio's percentiles.

    .venv/bin/python bench/combined_faults.py [--runs 200] [--seed 1] [--campaign campaigns/ed7220c.toml]
                                              [--actuator-first]
"""
from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from ftc_core.campaign import draw, execute, spec
from ftc_core.faults import ActuatorFault
from ftc_core.sensor_faults import SensorFault
from ftc_core.simulate import simulate_ftc

ROOT = Path(__file__).resolve().parents[1]


def faults(i: int, seed: int, n: int, tau_max: np.ndarray, actuator_first: bool = False):
    rng = np.random.Generator(np.random.Philox(np.random.SeedSequence(seed, spawn_key=(i,))))
    joint, encoder = int(rng.integers(n)), ("primary", "backup")[rng.integers(2)]
    t1 = rng.uniform(1.5, 4.0)
    if rng.random() < 0.5:
        sensor = SensorFault(joint, encoder, "drift", t1, float(rng.choice([-1, 1]) * rng.uniform(0.005, 0.2)))
    else:
        sensor = SensorFault(joint, encoder, "stuck", t1)
    j = int(rng.integers(n))
    actuator = ActuatorFault(j, "abrupt", rng.uniform(t1 + 0.5, 8.0),
                             float(rng.choice([-1, 1]) * rng.uniform(0.05, 0.6) * tau_max[j]))
    if actuator_first:
        sensor, actuator = replace(sensor, t0=actuator.t0), replace(actuator, t0=sensor.t0)
    return sensor, actuator


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--campaign", default=str(ROOT / "campaigns" / "ed7220c.toml"))
    ap.add_argument("--actuator-first", action="store_true", help="the actuator fault first, then the sensor fault")
    args = ap.parse_args()
    c = spec.load(args.campaign)
    robot = execute.robot_for(c)
    on, off = (execute.params_for(robot, c, c.configs[0], sensor_ftc=flag) for flag in (True, False))
    tau_max = np.array(c.limits["tau_max"])
    latched = diverged = worse = 0
    ratios = []
    for i in range(args.runs):
        run = draw.draw(c, c.seed, i)
        sensor, actuator = faults(i, args.seed, robot.n, tau_max, args.actuator_first)
        scale = run.mass_scale + run.inertia_scale + run.friction_scale
        kw = dict(faults=[actuator], sensor_faults=[sensor], q_quantum=c.q_quantum, noise_std=c.noise_std,
                  seed=run.noise_seed, dt=c.dt, friction=c.friction,
                  plant_scale=None if all(x == 1.0 for x in scale) else np.array(scale))
        ftc, no = (simulate_ftc(robot, run.references, c.duration, p, **kw) for p in (on, off))
        healthy = [(j, e) for j in range(robot.n) for e in ("primary", "backup") if (j, e) != (sensor.joint, sensor.encoder)]
        blamed = [f"{robot.joint_names[j]} {e}" for j, e in healthy if ftc.isolation_time(j, e) < np.inf]
        runaway = [bool(not np.all(np.isfinite(r.error)) or np.abs(r.error).max() > 0.5) for r in (ftc, no)]
        rms = [float(r.rms_error(actuator.t0, c.duration)[actuator.joint]) for r in (ftc, no)]
        ratio = rms[0] / rms[1]
        ratios.append(ratio)
        latched += bool(blamed)
        diverged += runaway[0] and not runaway[1]
        worse += ratio > 2
        if blamed or (runaway[0] and not runaway[1]) or ratio > 2:
            print(f"run {i}: sensor {robot.joint_names[sensor.joint]} {sensor.encoder} {sensor.kind} "
                  f"{sensor.magnitude:+.3g} at {sensor.t0:.2f} s, actuator {robot.joint_names[actuator.joint]} "
                  f"{actuator.magnitude:+.3g} N m at {actuator.t0:.2f} s: RMS after {1e3 * rms[0]:.3g} mrad "
                  f"(sensor FTC off {1e3 * rms[1]:.3g}){'; latched healthy ' + ', '.join(blamed) if blamed else ''}"
                  f"{'; diverged only with FTC' if runaway[0] and not runaway[1] else ''}")
    r = np.array(ratios)
    finite = r[np.isfinite(r)]             # a run whose state blew up either way has no ratio
    order = ", actuator fault first" if args.actuator_first else ""
    print(f"{args.runs} runs ({Path(args.campaign).name}, seed {args.seed}{order}): a healthy encoder latched in {latched}, "
          f"diverged only with FTC {diverged}, actuator-faulted joint's RMS after the fault more than 2x sensor FTC "
          f"off's in {worse}; ratio FTC / off p50 {np.median(finite):.3g}, p90 {np.percentile(finite, 90):.3g} "
          f"(over the {finite.size} runs that stayed finite)")


if __name__ == "__main__":
    main()
