"""Run a campaign's batches on the local cores or on a Dask cluster, writing parts as they finish.

Local (no --scheduler): a concurrent.futures.ProcessPoolExecutor with one process per core;
no server to start.  --scheduler tcp://host:port: a dask.distributed Client on that cluster;
its workers need only this package installed (they import ftc_core.campaign.execute).
Either way the tasks are the same batches of run indices and the rows depend on (seed, index)
alone, so the same --runs and --seed give the same table.
"""
from __future__ import annotations

import ctypes
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

from .execute import run_batch
from .store import Store


def max_local_workers() -> int:
    """The most local worker processes --workers may ask for: 4 per core.  Beyond the cores
    they only share them; far beyond, the pool's start-up alone takes minutes."""
    return 4 * (os.cpu_count() or 1)


def check_scheduler(address: str) -> None:
    """A Dask scheduler address, tcp://host:port (or host:port), checked before connecting."""
    from urllib.parse import urlsplit

    from .spec import CampaignError

    parts = urlsplit(address if "://" in address else f"tcp://{address}")
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme not in ("tcp", "tls", "ucx", "inproc", "ws", "wss") or not parts.hostname or port is None:
        raise CampaignError("--scheduler", None, f"must be a Dask scheduler address tcp://host:port, got {address!r}")


def keep_freed_memory() -> None:
    """glibc malloc in this process: no arrays below 32 MB mapped on their own, freed memory kept.

    A run allocates and frees many numpy arrays of 0.1 to 15 MB; by default glibc maps each
    anew (and trims the heap), so every one page-faults again on first touch.  Called in the
    local worker processes (and the one process of --workers 1), not in a Dask worker, whose
    memory is the cluster's to manage."""
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:              # not glibc: nothing to tune
        return
    m_trim_threshold, m_mmap_threshold = -1, -3          # malloc.h
    libc.mallopt(m_mmap_threshold, 32 << 20)
    libc.mallopt(m_trim_threshold, 1 << 30)


def batches(indices: list[int], workers: int, size: int | None = None) -> list[list[int]]:
    """Consecutive runs per task: about 4 tasks per worker, at most 16 runs each (a few s of work:
    the progress bar and --resume move in these steps, and the last tasks end close together)."""
    if not indices:
        return []
    size = size or max(1, min(16, math.ceil(len(indices) / (4 * workers))))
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
    """Run the campaign's runs that `store` does not hold yet.

    Parameters
    ----------
    campaign : Campaign
        The SPEC (spec.load).
    seed : int
        Run i is drawn from (seed, i) alone.
    runs : int
        Runs 0 .. runs - 1.
    store : Store
        Where the rows go (DIR/runs.parquet).
    resume : bool
        Keep the rows already stored and run only the others.
    scheduler : str, optional
        A Dask scheduler address; None: local processes.
    workers : int, optional
        Local worker processes (default: the cores).
    batch : int, optional
        Runs per task.
    progress : bool
        Show the progress bar on stderr.

    Returns
    -------
    dict
        The timing of this invocation (see timing()).
    """
    done = store.start(resume)
    todo = [i for i in range(runs) if i not in done]
    bar = Progress(runs, runs - len(todo), progress)
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    finished: list[dict] = []

    def take(rows):
        store.write(rows)
        finished.extend({k: r[k] for k in ("fault_free", "c_time", "cpu_time", "wall_time")} for r in rows)
        bar.update(len({r["run"] for r in rows}))

    tasks = []
    if scheduler:
        from distributed import Client, as_completed as dask_completed

        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError) as exc:
            from .spec import CampaignError
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise CampaignError("--scheduler", None, f"cannot reach {scheduler}: {reason}") from None
        with client:
            workers = workers or sum(w["nthreads"] for w in client.scheduler_info()["workers"].values())
            tasks = batches(todo, max(workers, 1), batch)
            futures = [client.submit(run_batch, campaign, seed, b, pure=False) for b in tasks]
            for future in dask_completed(futures):
                take(future.result())
    else:
        workers = workers or os.cpu_count() or 1
        tasks = batches(todo, workers, batch)
        workers = max(1, min(workers, len(tasks)))      # no idle process for a task that does not exist
        if workers == 1:
            keep_freed_memory()
            for b in tasks:
                take(run_batch(campaign, seed, b))
        else:
            with ProcessPoolExecutor(max_workers=workers, initializer=keep_freed_memory) as pool:
                for future in as_completed([pool.submit(run_batch, campaign, seed, b) for b in tasks]):
                    take(future.result())
    return timing(finished, len(todo), time.perf_counter() - start, workers, len(tasks),
                  scheduler or "local processes", (load_before, os.getloadavg()[0]), campaign.duration)


def timing(rows: list[dict], runs: int, wall: float, workers: int, tasks: int, scheduler: str, load,
           duration: float) -> dict:
    """Throughput of this invocation, and what it implies on an idle machine.

    Rows carry the CPU time of their C loop calls (c_time), their whole CPU time (simulation
    and metrics) and their wall time.  CPU time does not grow with the machine's load, so
    - single_loop_c_s, the median C time of the fault-free rows (each exactly one loop of
      the run's duration), is the single-run C throughput's inverse;
    - cpu_per_run_s / workers is the campaign's time per run when the workers have their cores;
    - efficiency = single_loop_c_s / cpu_per_run_s: the campaign's projected throughput over
      workers x the single-run C throughput (each faulty run also simulates its twins);
    - loops_per_run = (c_s / runs) / single_loop_c_s: the loops a run costs, twins included,
      and c_busy = c_s / (wall_s x workers): the share of the workers' time in C loops;
    - outside_runs: the share of worker wall time not spent inside a run (scheduling,
      start-up, waiting for the last batches)."""
    out = {"runs_done_now": runs, "wall_s": wall, "workers": workers, "tasks": tasks, "scheduler": scheduler,
           "load_average": list(load), "runs_per_s": runs / wall if runs and wall > 0 else None}
    if not rows:
        return out
    runs_cpu = sum(r["cpu_time"] for r in rows)
    out.update(cpu_s=runs_cpu, c_s=sum(r["c_time"] for r in rows), c_share=sum(r["c_time"] for r in rows) / runs_cpu,
               outside_runs=max(0.0, 1 - sum(r["wall_time"] for r in rows) / (wall * workers)),
               cpu_per_run_s=runs_cpu / runs)
    clean = sorted(r["c_time"] for r in rows if r["fault_free"])
    out["single_loop_c_s"] = clean[len(clean) // 2] if clean else None
    out["projected_runs_per_s"] = workers / out["cpu_per_run_s"]
    out["projected_10000_runs_s"] = 10000 * out["cpu_per_run_s"] / workers
    if clean:
        out["efficiency"] = out["single_loop_c_s"] / out["cpu_per_run_s"]
        out["loops_per_run"] = out["c_s"] / runs / out["single_loop_c_s"]
    out["c_busy"] = out["c_s"] / (wall * workers) if wall > 0 else None
    out["text"] = (f"{runs} runs of {duration:g} s in {wall:.1f} s on {workers} workers ({scheduler}, load average "
                   f"{load[0]:.1f}-{load[1]:.1f}): {out['runs_per_s']:.2f} runs/s; CPU per run {out['cpu_per_run_s'] * 1e3:.0f} ms "
                   f"({100 * out['c_share']:.0f} % in the C loop), so 10,000 runs take "
                   f"{out['projected_10000_runs_s'] / 60:.1f} min on {workers} free cores")
    if clean:
        out["text"] += (f"; one {duration:g} s C loop {out['single_loop_c_s'] * 1e3:.0f} ms CPU: the campaign reaches "
                        f"{100 * out['efficiency']:.0f} % of workers x single-run C throughput, a run costing "
                        f"{out['loops_per_run']:.2f} loops with its twins")
    if out["c_busy"] is not None:
        out["text"] += f"; the workers spent {100 * out['c_busy']:.0f} % of the wall time in C loops"
    out["text"] += f"; worker time outside runs {100 * out['outside_runs']:.0f} %"
    return out
