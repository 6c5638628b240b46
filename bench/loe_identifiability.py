"""When can the tick tell a loss of effectiveness from an additive fault? (issue 12, item 5)

Under a loss rho the actuator delivers (1 - rho) tau, so the torque the model misses is
M d = -rho tau; under an additive fault it is f(t).  d is the feeding observer's injection (the
acceleration the model misses at the commanded torque) and M the mass matrix at its estimate.
This script runs the first `--runs` draws of a campaign with rho adaptation off (f_hat alone
compensates, as shipped) and, per faulty joint, regresses M d with an intercept, all signals
low-passed 50 ms, on two torques:
  - the command tau: the slope is -rho;
  - the nominal torque tau + f_hat, the command without the additive estimate, which an
    additive fault's compensation does not move: with f_hat ~ -rho/(1 - rho) tau_nominal under a
    loss, the slope is -rho/(1 - rho).
A loss is accepted where the nominal torque varies (its standard deviation above
`--excitation`, N m: the motion excites), both fits reach R^2 >= `--r2`, and their two
estimates of rho agree within 0.05.  An additive fault that grows or switches moves the command
through its compensation, which the first fit alone takes for a loss; the second fit does not.

Batch (default): one fit over the window from 0.3 s after the onset to the end, knowing the
onset, the best a batch identifier can do.  `--online T`: recursive fits with exponential
forgetting over T seconds from t = 0, the estimate held at its last accepted value, judged at
the end, as a tick could run it.  `--windows T`: one batch fit per consecutive T-second window
from t = 0, the estimate taking each accepted window's value (a tick's other option).  Per fault class and motion it prints the runs, how many were
accepted (ever, after the onset), how many end within 0.05 of rho (additive faults: of 0), and
the largest rho accepted on runs without a loss; a run is exciting when the nominal torque's
standard deviation from 0.3 s after the onset exceeds `--excitation`.

    .venv/bin/python bench/loe_identifiability.py [--campaign campaigns/ed7220c_loe.toml] [--runs 300] [--online 3 | --windows 2]
"""
from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy.signal import lfilter

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import ftc_core  # noqa: E402
from ftc_core.campaign import draw, spec  # noqa: E402
from ftc_core.campaign.execute import params_for  # noqa: E402
from ftc_core.simulate import simulate_ftc  # noqa: E402

LOWPASS = 0.05        # s, on M d and both torques
SETTLE = 0.3          # s after the onset before the batch window starts
AGREEMENT = 0.05      # the two fits' estimates of rho must agree within this
TOLERANCE = 0.05      # |rho estimate - rho| counted as right (item 5's)
RHO_MAX = 0.9         # the law's bound on rho_hat


def low_pass(x: np.ndarray, tau: float, dt: float) -> np.ndarray:
    """First-order low-pass (exponential forgetting over tau), from 0."""
    a = dt / (tau + dt)
    return lfilter([a], [1, a - 1], x)


def moments(x, y, weigh) -> tuple:
    """(var x, var y, cov x y) under the averaging `weigh` (a mean, or a forgetting filter)."""
    mx, my = weigh(x), weigh(y)
    return weigh(x * x) - mx * mx, weigh(y * y) - my * my, weigh(x * y) - mx * my


def identify(missing, command, nominal, weigh, excitation: float, r2: float):
    """(estimate of rho, accepted) from the two fits, elementwise over what `weigh` returns."""
    vc, vy, cc = moments(command, missing, weigh)
    vn, _, cn = moments(nominal, missing, weigh)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho_command, slope_nominal = -cc / vc, cn / vn
        rho_nominal = -slope_nominal / (1 - slope_nominal)
        accepted = ((np.sqrt(np.maximum(vn, 0)) > excitation) & (cc * cc >= r2 * vc * vy)
                    & (cn * cn >= r2 * vn * vy) & (np.abs(rho_command - rho_nominal) <= AGREEMENT))
    return np.clip(rho_command, 0, RHO_MAX), accepted


def held(estimate: np.ndarray, accepted: np.ndarray) -> np.ndarray:
    """The estimate held at its last accepted value, 0 before the first."""
    last = np.maximum.accumulate(np.where(accepted, np.arange(accepted.size), -1))
    return np.where(last >= 0, estimate[np.maximum(last, 0)], 0.0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", default="campaigns/ed7220c_loe.toml")
    ap.add_argument("--runs", type=int, default=300)
    ap.add_argument("--excitation", type=float, default=0.3)
    ap.add_argument("--r2", type=float, default=0.5)
    ap.add_argument("--online", type=float, default=None, metavar="T")
    ap.add_argument("--windows", type=float, default=None, metavar="T")
    args = ap.parse_args(argv)
    campaign = spec.load(args.campaign)
    robot = ftc_core.load(campaign.robot)
    params = params_for(robot, campaign, campaign.configs[0], adapt_rho=False)
    dt = campaign.dt
    rows = defaultdict(lambda: [0, 0, 0, 0, 0, 0.0])   # (class, motion) -> runs, exciting, accepted, right,
    # right among the exciting, largest spurious
    for index in range(args.runs):
        run = draw.draw(campaign, campaign.seed, index)
        if run.encoder is not None:
            continue
        faults = [] if run.fault_free else [run.fault(campaign)]
        res = simulate_ftc(robot, list(run.references), campaign.duration, params, dt=dt, faults=faults,
                           friction=campaign.friction, q_quantum=campaign.q_quantum,
                           noise_std=campaign.noise_std, seed=run.noise_seed)
        steps = res.tau.shape[0]
        d, q = res.state_block("dp")[:steps], res.state_block("q1p")[:steps]
        missing_all = np.einsum("kij,kj->ki", robot.mass_matrix(q), d)
        onset = 0 if run.fault_free else int(round(run.onset / dt))
        for j in range(robot.n) if run.fault_free else [run.joint]:
            signals = [low_pass(s, LOWPASS, dt) for s in
                       (missing_all[:, j], res.tau[:, j], res.tau[:, j] + res.f_hat[:steps, j])]
            if args.windows is not None:
                size = int(round(args.windows / dt))
                track, ever = np.zeros(steps), False
                value = 0.0
                for start in range(0, steps - size + 1, size):
                    w = slice(start, start + size)
                    estimate, accepted = identify(*(s[w] for s in signals), np.mean, args.excitation, args.r2)
                    if accepted:
                        value = float(estimate)
                        ever = ever or start + size > onset
                    track[start + size - 1:] = value
                final = float(track[-1])
            elif args.online is None:
                window = slice(onset + int(SETTLE / dt), steps)
                estimate, accepted = identify(*(s[window] for s in signals), np.mean, args.excitation, args.r2)
                final, ever = (float(estimate) if accepted else 0.0), bool(accepted)
            else:
                estimate, accepted = identify(*signals, lambda x: low_pass(x, args.online, dt), args.excitation,
                                              args.r2)
                accepted[:int(args.online / dt)] = False       # the first window is not full
                track = held(estimate, accepted)
                final, ever = float(track[-1]), bool(accepted[onset:].any())
            rho = run.magnitude if run.fault_class == "actuator_loe" else 0.0
            exciting = signals[2][onset + int(SETTLE / dt):].std() > args.excitation
            right = abs(final - rho) <= TOLERANCE
            row = rows[(run.fault_class or "fault_free", run.motion)]
            row[:5] = [row[0] + 1, row[1] + exciting, row[2] + ever, row[3] + right, row[4] + (right and exciting)]
            if rho == 0.0:
                row[5] = max(row[5], final if args.online is None and args.windows is None else float(track.max()))
    mode = "batch, from the onset + 0.3 s" if args.online is None else f"online, forgetting over {args.online:g} s"
    print(f"{args.campaign}, seed {campaign.seed}, first {args.runs} draws, rho adaptation off; {mode}; "
          f"exciting: nominal torque std > {args.excitation:g} N m; R^2 >= {args.r2:g} on both fits")
    print("class, motion: runs | exciting after the onset | accepted | end within 0.05 of rho (of them exciting) | "
          "largest rho accepted without a loss")
    for (kind, motion), (runs, exciting, accepted, right, right_exciting, spurious) in sorted(rows.items()):
        print(f"  {kind}, {motion}: {runs} | {exciting} | {accepted} | {right} ({right_exciting}) | {spurious:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
