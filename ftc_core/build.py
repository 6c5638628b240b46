"""Compile a generated/<robot>/ folder into a shared library, once per source hash.

The library is cached under $FTC_CORE_CACHE (default ~/.cache/ftc_core), named by the
SHA-256 of the C sources and the compiler command, so an edited or regenerated folder
is rebuilt and an unchanged one is loaded at once.  Written to a temporary name and
renamed, so concurrent test workers never load a half-written file.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Wno-unused-parameter"]


class BuildError(RuntimeError):
    """The C compiler is missing or rejected the generated code."""


def compiler() -> str:
    cc = os.environ.get("CC", "cc")
    if shutil.which(cc) is None:
        raise BuildError(f"C compiler '{cc}' not found: install gcc (or set CC)")
    return cc


def cache_dir() -> Path:
    root = os.environ.get("FTC_CORE_CACHE") or Path.home() / ".cache" / "ftc_core"
    return Path(root)


def sources(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.c"))


def shared_library(folder: Path) -> Path:
    """Path to the compiled library of `folder`, building it if needed."""
    folder = Path(folder)
    srcs = sources(folder)
    if not srcs:
        raise BuildError(f"{folder}: no C sources")
    cc = compiler()
    digest = hashlib.sha256(" ".join([cc, *CFLAGS]).encode())
    for src in srcs + sorted(folder.glob("*.h")):
        digest.update(src.name.encode() + b"\0" + src.read_bytes())
    target = cache_dir() / f"{folder.name}-{digest.hexdigest()[:20]}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=target.parent, suffix=".so", delete=False) as tmp:
        tmp_path = Path(tmp.name)
    cmd = [cc, *CFLAGS, "-I", str(folder), *map(str, srcs), "-o", str(tmp_path), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        tmp_path.unlink(missing_ok=True)
        raise BuildError(f"compiling {folder} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    os.replace(tmp_path, target)
    return target
