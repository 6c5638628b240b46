"""Run a campaign's batches on the local cores or on a Dask cluster, writing parts as they finish.

Local (no --scheduler): a concurrent.futures.ProcessPoolExecutor with one process per core;
no server to start.  --scheduler tcp://host:port: a dask.distributed Client on that cluster;
its workers need only this package installed (they import ftc_core.campaign.execute).
Either way the tasks are the same batches of run indices and the rows depend on (seed, index)
alone, so the same --runs and --seed give the same table.
"""
from __future__ import annotations

import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

from .execute import run_batch
from .store import Store


def batches(indices: list[int], workers: int, size: int | None = None) -> list[list[int]]:
    """Consecutive runs per task: about 4 tasks per worker, at most 64 runs each."""
    if not indices:
        return []
    size = size or max(1, min(64, math.ceil(len(indices) / (4 * workers))))
    return [indices[k:k + size] for k in range(0, len(indices), size)]


class Progress:
    """A progress bar on stderr: runs done, runs/s and ETA (a line every few s when not a TTY)."""

    def __init__(self, total: int, done: int, enabled: bool = True, stream=None):
        self.total, self.done, self.start_done = total, done, done
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.t0 = time.perf_counter()
        self.last = -math.inf

    def update(self, count: int) -> None:
        self.done += count
        now = time.perf_counter()
        if not self.enabled or (now - self.last < (0.2 if self.tty else 5.0) and self.done < self.total):
            return
        self.last = now
        rate = (self.done - self.start_done) / max(now - self.t0, 1e-9)
        left = (self.total - self.done) / rate if rate > 0 else math.inf
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        eta = f"{int(left // 60)}:{int(left % 60):02d}" if math.isfinite(left) else "?"
        line = (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs  "
                f"{rate:.1f} runs/s  ETA {eta}")
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        if self.tty and self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def execute(campaign, seed: int, runs: int, store: Store, *, resume: bool = False, scheduler: str | None = None,
            workers: int | None = None, batch: int | None = None, progress: bool = True) -> dict:
    """Run what is not done yet; returns timing figures (wall, C time, workers, tasks)."""
    done = store.start(resume)
    todo = [i for i in range(runs) if i not in done]
    bar = Progress(runs, runs - len(todo), progress)
    start = time.perf_counter()
    c_time = 0.0
    if scheduler:
        from distributed import Client, as_completed as dask_completed

        with Client(scheduler, timeout="30s") as client:
            workers = workers or sum(w["nthreads"] for w in client.scheduler_info()["workers"].values())
            tasks = batches(todo, max(workers, 1), batch)
            futures = [client.submit(run_batch, campaign, seed, b, pure=False) for b in tasks]
            for future in dask_completed(futures):
                rows = future.result()
                store.write(rows)
                c_time += sum(r["c_time"] for r in rows)
                bar.update(len({r["run"] for r in rows}))
    else:
        workers = workers or os.cpu_count() or 1
        tasks = batches(todo, workers, batch)
        if workers == 1:
            for b in tasks:
                rows = run_batch(campaign, seed, b)
                store.write(rows)
                c_time += sum(r["c_time"] for r in rows)
                bar.update(len(b))
        else:
            with ProcessPoolExecutor(max_workers=workers) as pool:
                futures = {pool.submit(run_batch, campaign, seed, b): b for b in tasks}
                for future in as_completed(futures):
                    rows = future.result()
                    store.write(rows)
                    c_time += sum(r["c_time"] for r in rows)
                    bar.update(len(futures[future]))
    wall = time.perf_counter() - start
    return {"runs_done_now": len(todo), "wall_s": wall, "c_time_s": c_time, "workers": workers,
            "tasks": len(tasks) if todo else 0, "runs_per_s": len(todo) / wall if todo and wall > 0 else None,
            "scheduler": scheduler or "local processes"}


def serial_throughput(campaign, seed: int, count: int = 4, first: int = 0) -> dict:
    """The same runs in this process, one after the other: runs/s of one core with no
    scheduling at all (the reference the campaign's throughput is compared with).  One run
    first, untimed, loads the robot and designs the gains."""
    run_batch(campaign, seed, [first + count])
    start = time.perf_counter()
    rows = run_batch(campaign, seed, list(range(first, first + count)))
    wall = time.perf_counter() - start
    return {"runs": count, "wall_s": wall, "runs_per_s": count / wall,
            "c_time_s": sum(r["c_time"] for r in rows)}
