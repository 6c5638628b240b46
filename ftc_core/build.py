"""Compile a generated/<robot>/ folder into a shared library, once per source hash.

The library holds the generated C and the robot's CPython extension (ftc_core.extension,
written from the manifest), so the same file serves ctypes (the loops) and Python calls.
Each translation unit (the generated C is one per model function, plus the simulation loops
and the extension) is compiled to an object by its own compiler process, as many at a time
as this process may use CPUs, and the objects are linked into one shared library.
It is cached under $FTC_CORE_CACHE (default ~/.cache/ftc_core), named by the SHA-256 of
the C sources, the compiler command and the Python/numpy ABI, so an edited or regenerated
folder is rebuilt and an unchanged one is loaded at once.  Written to a temporary name and
renamed, so concurrent test workers never load a half-written file.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from . import extension

CFLAGS = ["-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-Wno-unused-parameter"]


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
    ext_source = extension.folder_source(folder)
    includes = [str(folder), sysconfig.get_paths()["include"], np.get_include()]
    digest = hashlib.sha256(" ".join([cc, *CFLAGS, sys.version, np.__version__, *includes[1:]]).encode())
    for src in srcs + sorted(folder.glob("*.h")):
        digest.update(src.name.encode() + b"\0" + src.read_bytes())
    digest.update(b"extension\0" + ext_source.encode())
    target = cache_dir() / f"{folder.name}-{digest.hexdigest()[:20]}.so"
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=target.parent, suffix=".so", delete=False) as tmp:
        tmp_path = Path(tmp.name)
    with tempfile.TemporaryDirectory(dir=target.parent) as work:
        ext_c = Path(work) / f"{extension.module_name(folder.name)}.c"
        ext_c.write_text(ext_source)
        units = [*srcs, ext_c]
        objects = [Path(work) / f"{i}_{src.stem}.o" for i, src in enumerate(units)]
        compile_cmds = [[cc, *CFLAGS, *(f"-I{i}" for i in includes), "-c", str(src), "-o", str(obj)]
                        for src, obj in zip(units, objects)]
        link_cmd = [cc, "-shared", *map(str, objects), "-o", str(tmp_path), "-lm"]
        with ThreadPoolExecutor(max_workers=jobs()) as pool:       # biggest unit first
            order = sorted(range(len(units)), key=lambda k: -units[k].stat().st_size)
            procs = dict(zip(order, pool.map(_run, [compile_cmds[k] for k in order])))
        failed = [k for k in range(len(units)) if procs[k].returncode != 0]
        proc = procs[failed[0]] if failed else _run(link_cmd)
        cmd = compile_cmds[failed[0]] if failed else link_cmd
    if proc.returncode != 0:
        tmp_path.unlink(missing_ok=True)
        raise BuildError(f"compiling {folder} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    os.replace(tmp_path, target)
    return target


def jobs() -> int:
    """Compiler processes at a time: the CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                      # not Linux
        return os.cpu_count() or 1


def _run(cmd: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True)
