"""`make demo`: simulate the ED-7220C through its generated C and write plots and metrics.

Open-loop runs (the controllers come later): the arm released from a raised pose with and
without LuGre friction, and the friction model's own curves.  Writes to --out:
metrics.json, free_motion.png, friction.png.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from . import load

Q_RAISED = np.array([0.3, -0.8, 1.0, 0.5, 0.2])


def free_motion(robot, seconds: float = 3.0, dt: float = 1e-3) -> dict:
    """Release from Q_RAISED under gravity with zero torque; friction on and off."""
    steps = int(round(seconds / dt))
    runs = {}
    for label, friction in (("friction", True), ("frictionless", False)):
        start = time.perf_counter()
        traj = robot.rollout(robot.state(Q_RAISED), np.zeros((steps, robot.n)), dt, friction)
        wall = time.perf_counter() - start
        n = robot.n
        energy = robot.functions["energy"](traj[:, :n], traj[:, n:2 * n], traj[:, 2 * n:])
        runs[label] = {"t": dt * np.arange(steps + 1), "traj": traj, "energy": energy.sum(axis=1),
                       "wall_s": wall}
    return runs


def friction_curves(robot, joint: int = 0) -> dict:
    """Steady-state torque over velocity and a pre-sliding loop, from the generated friction."""
    p = robot.manifest["joints"][joint]["friction"]
    speeds = np.linspace(-0.3, 0.3, 121)
    v = np.zeros((speeds.size, robot.n))
    v[:, joint] = speeds
    z = np.zeros_like(v)
    for _ in range(20000):                                  # 2 s at 0.1 ms: bristles settle
        zdot, force = robot.friction(v, z)
        z += 1e-4 * zdot
    amplitude, h = 0.8 * p["fc"] / p["sigma0"], 1e-5
    t = np.arange(0.0, 2.0, h)
    x = amplitude * np.sin(2 * np.pi * t)
    vel = amplitude * 2 * np.pi * np.cos(2 * np.pi * t)
    zj, loop = np.zeros(robot.n), np.empty(t.size)
    for k in range(t.size):
        vk = np.zeros(robot.n)
        vk[joint] = vel[k]
        zd, f = robot.friction(vk, zj)
        loop[k] = f[joint]
        zj += h * zd
    return {"speeds": speeds, "steady": force[:, joint], "x": x, "loop": loop, "params": p}


def plot(robot, runs: dict, curves: dict, out: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = robot.n
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, run in runs.items():
        for j in range(n):
            axes[0].plot(run["t"], run["traj"][:, j], ls="-" if label == "friction" else "--",
                         color=f"C{j}", label=f"{robot.joint_names[j]} ({label})")
        axes[1].plot(run["t"], run["energy"] - run["energy"][0], label=label)
    axes[0].set_ylabel("q [rad]")
    axes[0].legend(fontsize=7, ncol=2)
    axes[1].set_ylabel("E(t) - E(0) [J]")
    axes[1].set_xlabel("t [s]")
    axes[1].legend()
    fig.suptitle(f"{robot.name}: released from rest under gravity, tau = 0")
    paths = [out / "free_motion.png"]
    fig.savefig(paths[0], dpi=110)
    plt.close(fig)

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    a1.plot(curves["speeds"], curves["steady"])
    a1.set_xlabel("velocity [rad/s]")
    a1.set_ylabel("steady-state friction [N m]")
    a1.set_title("Stribeck curve + viscous")
    a2.plot(1e3 * curves["x"], curves["loop"])
    a2.set_xlabel("displacement [mrad]")
    a2.set_ylabel("friction [N m]")
    a2.set_title("pre-sliding hysteresis")
    fig.suptitle(f"{robot.name}: LuGre friction of joint {robot.joint_names[0]}")
    fig.tight_layout()
    paths.append(out / "friction.png")
    fig.savefig(paths[1], dpi=110)
    plt.close(fig)
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="ed7220c")
    ap.add_argument("--out", type=Path, default=Path("out"))
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    robot = load(args.robot)
    runs = free_motion(robot)
    curves = friction_curves(robot)
    metrics = {
        "robot": robot.name,
        "free_motion": {label: {
            "wall_time_s": run["wall_s"], "steps": int(run["traj"].shape[0] - 1),
            "energy_change_J": float(run["energy"][-1] - run["energy"][0]),
            "max_energy_increase_per_step_J": float(np.max(np.diff(run["energy"]))),
            "final_q_rad": run["traj"][-1, :robot.n].tolist()} for label, run in runs.items()},
        "friction_joint0": {"peak_presliding_N_m": float(np.max(np.abs(curves["loop"]))),
                            "fs_N_m": curves["params"]["fs"]},
    }
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
    for path in plot(robot, runs, curves, args.out):
        print(f"wrote {path}")
    print(f"wrote {args.out / 'metrics.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
