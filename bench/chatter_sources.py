"""Where the firmware tick's fault-free torque chatter comes from (issue 12, item 6).

The chatter is the campaign's metric (ftc_core.campaign.metrics.chatter): per joint, the RMS of
the commanded torque minus its centred 20 ms moving average.  This script runs the first
`--runs` fault-free draws of a campaign (seed from the file) in the tick at the campaign's
defaults, and again without the observers' dead band, with the encoders made ideal, quantised
only, noisy only, and with the friction compensation off.  It prints per joint the largest and
the median chatter of each variant, and of the reference torque alone (M q_d'' + C q_d' + G +
the steady friction at q_d', along the reference): what any controller that tracks the motion
commands, which the metric counts too.

    .venv/bin/python bench/chatter_sources.py [--campaign campaigns/ed7220c.toml] [--runs 25]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import ftc_core  # noqa: E402
from ftc_core.campaign import draw, spec  # noqa: E402
from ftc_core.campaign.execute import params_for  # noqa: E402
from ftc_core.campaign.metrics import chatter  # noqa: E402
from ftc_core.simulate import simulate_ftc  # noqa: E402
from ftc_core.trajectory import reference  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", default="campaigns/ed7220c.toml")
    ap.add_argument("--runs", type=int, default=25)
    args = ap.parse_args(argv)
    campaign = spec.load(args.campaign)
    robot = ftc_core.load(campaign.robot)
    config = campaign.configs[0]
    window = int(round(campaign.detection["chatter_window"] / campaign.dt))
    shipped = params_for(robot, campaign, config)
    variants = {  # label: (tick parameters, encoder count, encoder noise)
        "as shipped": (shipped, campaign.q_quantum, campaign.noise_std),
        "observer dead band off": (shipped.with_(obs_deadband=0.0), campaign.q_quantum, campaign.noise_std),
        "ideal encoders": (shipped, 0.0, 0.0),
        "quantisation only": (shipped, campaign.q_quantum, 0.0),
        "noise only": (shipped, 0.0, campaign.noise_std),
        "friction compensation off": (params_for(robot, campaign, config, friction_comp=False),
                                      campaign.q_quantum, campaign.noise_std),
    }
    runs, index = [], 0
    while len(runs) < args.runs:
        run = draw.draw(campaign, campaign.seed, index)
        index += 1
        if run.fault_free:
            runs.append(run)
    names = ", ".join(robot.joint_names)
    print(f"{args.campaign}: fault-free chatter [N m], {len(runs)} fault-free draws of seed {campaign.seed}, "
          f"per joint ({names}): max | median")
    for label, (params, quantum, noise) in variants.items():
        values = np.array([chatter(simulate_ftc(robot, list(run.references), campaign.duration, params,
                                                dt=campaign.dt, friction=campaign.friction, q_quantum=quantum,
                                                noise_std=noise, seed=run.noise_seed).tau.T, window)
                           for run in runs])
        print(f"  {label:26s} {np.array2string(values.max(axis=0), precision=3)} | "
              f"{np.array2string(np.median(values, axis=0), precision=3)}")
    values = np.array([chatter(reference_torque(robot, run, campaign).T, window) for run in runs])
    print(f"  {'reference torque alone':26s} {np.array2string(values.max(axis=0), precision=3)} | "
          f"{np.array2string(np.median(values, axis=0), precision=3)}")
    return 0


def reference_torque(robot, run, campaign) -> np.ndarray:
    """(steps, n): the model torque along the run's reference, with the steady friction."""
    n = robot.n
    ref = reference(run.references, campaign.dt * np.arange(campaign.steps))
    q, qd, qdd = ref[:, :n], ref[:, n:2 * n], ref[:, 2 * n:]
    return robot.rigid_body_torque(q, qd, qdd) + robot.steady_friction(qd)


if __name__ == "__main__":
    raise SystemExit(main())
