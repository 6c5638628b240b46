"""One set-up of the panel through the scenario machinery: validate, simulate, measure.

The set-up is validated as the file the panel would save: its TOML text is written to a
temporary <name>.toml and read by scenario.load, the loader `ftc run` uses, so the checks,
the messages and the run are exactly those of `ftc run <name>.toml`.  Messages name the
file as <name>.toml (not its temporary folder).
"""
from __future__ import annotations

import os
import tempfile
import threading
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from .. import metrics, scenario
from ..robot import load as load_robot
from .form import toml_text

# One set-up at a time: the loaded robots, their gains and the C work buffers are shared by
# every browser tab of the server.  Within a set-up, the variants run on WORKERS threads, each
# with its own loaded robot (its own C work buffers); the C loop runs without the GIL.
_SIMULATION = threading.Lock()
WORKERS = max(1, min(2, os.cpu_count() or 1))
_robots: dict = {}      # model -> [Robot], one per worker


class SetupError(ValueError):
    """A set-up the loader rejects; the message is the loader's, naming <name>.toml."""


@dataclass
class Outcome:
    scenario: object     # scenario.Scenario
    runs: list           # scenario.Run, one per variant
    metrics: dict        # metrics.compute (every joint, or the shown ones: evaluate)
    toml: str            # the file this run is the run of
    seconds: dict        # wall time: validate, simulate, metrics
    workers_cpu: float   # CPU seconds of the threads that simulated (run_variants)


def file_name(name: str | None) -> str:
    """The file a set-up is saved as: the loaded scenario's name, else panel.toml."""
    stem = "".join(c for c in (name or "") if c.isalnum() or c in "-_") or "panel"
    return f"{stem}.toml"


def validate(table: dict, name: str | None = None):
    """The set-up's scenario (scenario.load of its TOML), and that text."""
    text = toml_text(table)
    return _load_text(text, file_name(name)), text


def _load_text(text: str, filename: str):
    with tempfile.TemporaryDirectory(prefix="ftc-panel-") as folder:
        path = Path(folder) / filename
        path.write_text(text)
        try:
            return scenario.load(path)
        except scenario.ScenarioError as error:
            raise SetupError(str(error).splitlines()[0].replace(str(path), filename)) from None


def shown_joints(sc) -> set[int]:
    """The joints the page shows metrics of: the focus joints and those the claims name."""
    return set(sc.focus) | {sc.joints.index(c["joint"]) for c in sc.claims if c.get("joint") in sc.joints}


def evaluate(table: dict, name: str | None = None, *, every_joint: bool = True) -> Outcome:
    """Validate and run a set-up, and measure every joint (or only the `shown_joints`);
    SetupError if the loader (or the gain design) rejects it."""
    start = time.perf_counter()
    sc, text = validate(table, name)
    validated = time.perf_counter()
    with _SIMULATION:
        try:
            runs, workers_cpu = run_variants(sc)
        except scenario.ScenarioError as error:
            raise SetupError(str(error).splitlines()[0].replace(str(sc.path), sc.path.name)) from None
    simulated = time.perf_counter()
    result = metrics.compute(sc, runs, None if every_joint else shown_joints(sc))
    result["file"] = sc.path.name
    done = time.perf_counter()
    return Outcome(sc, runs, result, text, {"validate": validated - start, "simulate": simulated - validated,
                                            "metrics": done - simulated}, workers_cpu)


def run_variants(sc) -> tuple[list, float]:
    """scenario.run(sc), its variants shared round-robin among WORKERS threads (the same runs:
    each variant is one scenario.run_variant, whichever robot instance runs it); and the CPU
    seconds of the worker threads."""
    workers = min(WORKERS, len(sc.variants))
    if workers == 1:
        return scenario.run(sc), 0.0
    robots = _robots.setdefault(sc.model, [scenario.robot_for(sc)])
    while len(robots) < workers:
        robots.append(load_robot(sc.model))
    if tuple(robots[0].joint_names) != sc.joints:
        return scenario.run(sc, robot=robots[0]), 0.0      # scenario.run's error
    scenario.controller_gains(robots[0], sc)                # designed once, before the threads

    def share(w: int) -> tuple[list, float]:
        cpu = time.thread_time()
        runs = [(k, scenario.run_variant(robots[w], sc, v)) for k, v in enumerate(sc.variants) if k % workers == w]
        return runs, time.thread_time() - cpu

    with ThreadPoolExecutor(workers) as pool:
        parts = list(pool.map(share, range(workers)))
    done = sorted((kr for runs, _ in parts for kr in runs), key=lambda kr: kr[0])
    return [run for _, run in done], sum(cpu for _, cpu in parts)


def read_file(text: str, filename: str) -> dict:
    """A scenario file's table (for the form); SetupError naming the file if it is not TOML."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SetupError(f"{filename}: invalid TOML: {error}") from None


def warm_up(robot: str) -> None:
    """Compile and load the robot (once per worker) and design its default gains before the
    first Run."""
    table = {"title": "warm-up", "robot": robot, "duration": 0.01,
             "variants": [{"label": f"worker {w}"} for w in range(WORKERS)]}
    sc, _ = validate(table)
    with _SIMULATION:
        run_variants(sc)
