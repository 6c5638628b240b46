"""Where the runtime finds its data: the built-in scenarios, campaigns and generated robot models.

Installed (a wheel), they ship inside the package as ftc_core/data/scenarios,
ftc_core/data/campaigns and ftc_core/data/generated (pyproject.toml maps the repository's
scenarios/, campaigns/ and generated/ there).  In a source checkout (an editable install, the tests) they are those folders
themselves, next to ftc_core/.

A robot model is a generated folder (with manifest.json).  By name it is looked up, first
found wins, in: the folders given (`ftc --generated DIR`), then $FTC_GENERATED (folders
separated by os.pathsep), then the built-in models.  A path to a folder is used as it is.
A folder given, or an entry of $FTC_GENERATED, that is not a folder is an error (check_roots).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

from ftc_input import InputError

HERE = Path(__file__).resolve().parent
ENV_GENERATED = "FTC_GENERATED"


def _data(name: str) -> Path:
    packaged = HERE / "data" / name
    return packaged if packaged.is_dir() else HERE.parent / name


def scenario_dir() -> Path:
    """The built-in scenarios."""
    return _data("scenarios")


def campaign_dir() -> Path:
    """The built-in fault campaigns (`ftc campaign NAME`)."""
    return _data("campaigns")


def campaign_names() -> list[str]:
    """The built-in fault campaigns' names, sorted."""
    return sorted(p.stem for p in campaign_dir().glob("*.toml"))


def model_roots(generated: Sequence[os.PathLike] = ()) -> list[Path]:
    """Folders holding <robot>/manifest.json, in lookup order."""
    env = [Path(p) for p in os.environ.get(ENV_GENERATED, "").split(os.pathsep) if p]
    return [Path(p) for p in generated] + env + [_data("generated")]


def check_roots(generated: Sequence[os.PathLike] = ()) -> None:
    """InputError, naming --generated or $FTC_GENERATED and the entry, if a folder to look in
    is not one (a typo would otherwise be skipped in silence)."""
    def problem(path) -> str | None:
        if not os.fspath(path).strip():
            return f"must name a folder, got {os.fspath(path)!r}"
        return None if Path(path).is_dir() else "not a folder" if Path(path).exists() else "no such folder"

    for folder in generated:
        if problem(folder):
            raise InputError(f"--generated {folder}".rstrip(), None, problem(folder))
    for entry in os.environ.get(ENV_GENERATED, "").split(os.pathsep):
        if entry and problem(entry):
            raise InputError(f"${ENV_GENERATED}", None, f"entry {entry!r}: {problem(entry)} "
                                                        f"(folders separated by {os.pathsep!r})")


def find_model(robot: str | os.PathLike, generated: Sequence[os.PathLike] = (),
               relative_to: Path | None = None) -> Path | None:
    """A robot's generated folder: a path to one (relative to `relative_to` if given), or a
    name looked up in model_roots(generated); None if there is none."""
    text = os.fspath(robot)
    if os.sep in text or "/" in text or text in (".", ".."):
        folder = Path(text) if relative_to is None else (relative_to / text)
        return folder.resolve() if (folder / "manifest.json").is_file() else None
    if relative_to is None and (Path(text) / "manifest.json").is_file():
        return Path(text).resolve()
    for root in model_roots(generated):
        if (root / text / "manifest.json").is_file():
            return (root / text).resolve()
    return None


def known_models(generated: Sequence[os.PathLike] = ()) -> list[str]:
    names = {p.parent.name for root in model_roots(generated) for p in root.glob("*/manifest.json")}
    return sorted(names)
