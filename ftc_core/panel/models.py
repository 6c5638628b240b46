"""The robots the panel offers: the generated models the scenario loader finds by name."""
from __future__ import annotations

import json

from ..locate import find_model, known_models


def robots() -> list[str]:
    return known_models()


def joints_of(robot: str) -> list[str]:
    """The robot's joint names, from its manifest."""
    manifest = json.loads((find_model(robot) / "manifest.json").read_text())
    return [j["name"] for j in manifest["joints"]]
