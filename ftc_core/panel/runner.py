"""One set-up of the panel through the scenario machinery: validate, simulate, measure.

The set-up is validated as the file the panel would save: its TOML text is written to a
temporary <name>.toml and read by scenario.load, the loader `ftc run` uses, so the checks,
the messages and the run are exactly those of `ftc run <name>.toml`.  Messages name the
file as <name>.toml (not its temporary folder).
"""
from __future__ import annotations

import tempfile
import threading
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from .. import metrics, scenario
from .form import toml_text

# One simulation at a time: the loaded robots, their gains and the C work buffers are
# shared by every browser tab of the server.
_SIMULATION = threading.Lock()


class SetupError(ValueError):
    """A set-up the loader rejects; the message is the loader's, naming <name>.toml."""


@dataclass
class Outcome:
    scenario: object     # scenario.Scenario
    runs: list           # scenario.Run, one per variant
    metrics: dict        # metrics.compute
    toml: str            # the file this run is the run of
    seconds: dict        # wall time: validate, simulate, metrics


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


def evaluate(table: dict, name: str | None = None) -> Outcome:
    """Validate and run a set-up; SetupError if the loader (or the gain design) rejects it."""
    start = time.perf_counter()
    sc, text = validate(table, name)
    validated = time.perf_counter()
    with _SIMULATION:
        try:
            runs = scenario.run(sc)
        except scenario.ScenarioError as error:
            raise SetupError(str(error).splitlines()[0].replace(str(sc.path), sc.path.name)) from None
    simulated = time.perf_counter()
    result = metrics.compute(sc, runs)
    result["file"] = sc.path.name
    done = time.perf_counter()
    return Outcome(sc, runs, result, text, {"validate": validated - start, "simulate": simulated - validated,
                                            "metrics": done - simulated})


def read_file(text: str, filename: str) -> dict:
    """A scenario file's table (for the form); SetupError naming the file if it is not TOML."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SetupError(f"{filename}: invalid TOML: {error}") from None


def warm_up(robot: str) -> None:
    """Compile and load the robot and design its default gains before the first Run."""
    table = {"title": "warm-up", "robot": robot, "duration": 0.01}
    sc, _ = validate(table)
    with _SIMULATION:
        scenario.run(sc)
