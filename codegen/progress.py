"""Timed stages of a code generation run, reported as they finish ("  derivation: 1.23 s")."""
from __future__ import annotations

import time
from contextlib import contextmanager
from typing import Callable, Iterator

Progress = Callable[[str], None] | None


@contextmanager
def stage(progress: Progress, what: str) -> Iterator[None]:
    start = time.perf_counter()
    yield
    if progress:
        progress(f"  {what}: {time.perf_counter() - start:.2f} s")
