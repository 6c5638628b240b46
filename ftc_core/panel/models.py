"""The robots the panel offers: the generated models the scenario loader finds by name."""
from __future__ import annotations

import json

try:
    from ..locate import find_model, known_models
except ImportError:     # a runtime without ftc_core/locate.py: the repository's generated/ only
    from ..robot import REPO_GENERATED

    def known_models() -> list[str]:
        return sorted(p.parent.name for p in REPO_GENERATED.glob("*/manifest.json"))

    def find_model(name: str):
        folder = REPO_GENERATED / name
        return folder if (folder / "manifest.json").is_file() else None


def robots() -> list[str]:
    return known_models()


def joints_of(robot: str) -> list[str]:
    """The robot's joint names, from its manifest."""
    manifest = json.loads((find_model(robot) / "manifest.json").read_text())
    return [j["name"] for j in manifest["joints"]]
