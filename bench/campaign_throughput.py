"""Campaign throughput beside the single-run C throughput, both measured in this one run.

    .venv/bin/python bench/campaign_throughput.py [--runs 100] [--workers W]     (part of `make bench`)

1. Single run: the campaign's first run, fault-free, through simulate_ftc: the
   <robot>_ftc_loop C call alone (robot.ftc_loop timed by ftc_core.campaign.execute), its CPU
   time (time.thread_time) and wall time, best of 5.  W cores x its inverse is the single-run
   C throughput the campaign is held against.
2. Campaign: `campaigns/ed7220c.toml`, --runs runs (default 100) of 10 s on W local worker
   processes (default one per core) into a temporary folder, as `ftc campaign` runs them;
   runs/s from the wall time, and from the rows' CPU times (ftc_core.campaign.runner.timing):
   CPU per run, its share in the C loop, and the C loops per run (its C time over the median C
   time of its fault-free runs, one whole loop each: each faulty run also simulates its twins).
Wall figures move with the machine's load (the load average is printed with them); the CPU
ratios much less.  Prints a markdown table and writes it as JSON to out/campaign_bench.json.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from ftc_core.campaign import execute, runner, spec  # noqa: E402
from ftc_core.campaign.draw import draw  # noqa: E402
from ftc_core.campaign.store import Store  # noqa: E402
from ftc_core.simulate import simulate_ftc  # noqa: E402

SPEC = REPO / "campaigns" / "ed7220c.toml"
TARGET_10000_S = 300.0        # issue 11: 10,000 runs of 10 s in <= 5 min on this 2-core machine
TARGET_EFFICIENCY = 0.8       # >= 80 % of cores x single-run C throughput


def single_run(campaign, repeats: int = 5) -> dict:
    """Best of `repeats` fault-free simulate_ftc calls of the campaign's run 0: the C call's CPU and wall s."""
    robot = execute.robot_for(campaign)
    run = draw(campaign, campaign.seed, 0)
    params = execute.params_for(robot, campaign, campaign.configs[0])
    cpu, wall = [], []
    loop = robot.ftc_loop

    def timed(io):
        c0, w0 = execute.c_seconds(), time.perf_counter()
        try:
            return loop(io)
        finally:
            wall.append(time.perf_counter() - w0)
            cpu.append(execute.c_seconds() - c0)
    robot.ftc_loop = timed
    try:
        for _ in range(repeats):
            simulate_ftc(robot, run.references, campaign.duration, params, dt=campaign.dt, friction=campaign.friction,
                         q_quantum=campaign.q_quantum, noise_std=campaign.noise_std, seed=run.noise_seed)
    finally:
        robot.ftc_loop = loop
    return {"c_cpu_s": min(cpu), "c_wall_s": min(wall), "repeats": repeats}


def measure(runs: int, workers: int) -> dict:
    campaign = spec.load(SPEC)
    load_before = os.getloadavg()[0]
    single = single_run(campaign)
    with tempfile.TemporaryDirectory(prefix="campaign-bench-") as tmp:
        store = Store(Path(tmp), campaign.joint_names, Store.identity_of(SPEC, campaign.seed, runs))
        timing = runner.execute(campaign, campaign.seed, runs, store, workers=workers, progress=False)
    c_throughput = workers / single["c_cpu_s"]          # runs/s: every core running fault-free C loops
    return {"spec": str(SPEC.relative_to(REPO)), "runs": runs, "workers": workers, "duration_s": campaign.duration,
            "single_run": single, "single_run_c_runs_per_s": c_throughput, "campaign": timing,
            # the campaign's own fault-free rows time one whole loop each (its median: single_loop_c_s)
            "c_loops_per_run": timing["c_s"] / (runs * (timing.get("single_loop_c_s") or single["c_cpu_s"])),
            "efficiency_wall": timing["runs_per_s"] / c_throughput,
            "load_average": [load_before, os.getloadavg()[0]]}


def markdown(m: dict) -> str:
    t, s, w = m["campaign"], m["single_run"], m["workers"]
    load = f"load average {m['load_average'][0]:.1f}-{m['load_average'][1]:.1f}"
    rows = [
        ("single run: one 10 s `ftc_loop` C call", f"{s['c_cpu_s'] * 1e3:.1f} ms CPU, {s['c_wall_s'] * 1e3:.1f} ms wall",
         "—", f"best of {s['repeats']}, fault-free; {w} cores x its inverse: "
              f"{m['single_run_c_runs_per_s']:.1f} runs/s"),
        (f"campaign: {m['runs']} runs of {m['duration_s']:g} s, {w} local workers", f"{t['runs_per_s']:.2f} runs/s",
         f"≥ {TARGET_EFFICIENCY * m['single_run_c_runs_per_s']:.1f} runs/s",
         f"wall {t['wall_s']:.1f} s ({load}): {100 * m['efficiency_wall']:.0f} % of {w} cores x single-run C"),
        ("campaign CPU per run", f"{t['cpu_per_run_s'] * 1e3:.1f} ms",
         f"≤ {s['c_cpu_s'] / TARGET_EFFICIENCY * 1e3:.1f} ms",
         f"{100 * t['c_share']:.0f} % in the C loop, {m['c_loops_per_run']:.2f} C loops per run (the twins; one "
         f"loop {t['single_loop_c_s'] * 1e3:.1f} ms CPU in the campaign); "
         f"single-run C over it: {100 * s['c_cpu_s'] / t['cpu_per_run_s']:.0f} %"),
        ("10,000 runs on free cores (from CPU per run)", f"{t['projected_10000_runs_s'] / 60:.1f} min",
         f"≤ {TARGET_10000_S / 60:.0f} min", f"{w} workers; worker time outside runs {100 * t['outside_runs']:.0f} %"),
    ]
    head = "| quantity | measured | target | notes |\n|---|---|---|---|\n"
    return head + "\n".join(f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="campaign runs (default 100)")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local worker processes")
    args = ap.parse_args(argv)
    if args.runs < 1 or args.workers < 1:
        print("error: --runs and --workers must be >= 1", file=sys.stderr)
        return 2
    m = measure(args.runs, args.workers)
    table = markdown(m)
    print(f"\ncampaign throughput ({m['spec']}):\n\n{table}")
    out = REPO / "out"
    out.mkdir(exist_ok=True)
    (out / "campaign_bench.json").write_text(json.dumps({**m, "markdown": table}, indent=2) + "\n")
    print(f"\nwritten: {(out / 'campaign_bench.json').relative_to(REPO)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
