"""The front panel's latency: from clicking Run to every plot drawn, in headless Chromium.

    .venv/bin/python bench/panel_latency.py [--runs N]      (or `make bench-panel`)

Opens `ftc panel` on fig16 with the three preset variants (ftc, no ftc, fault-free; 12 s of
the firmware tick at 1 kHz each), clicks Run N + 1 times (the first warms the page) and takes
the time from the click to the last graph's 'plotly_afterplot' of that run (the driver of
tests/panel_browser.py; the same one the browser test uses), and the CPU seconds of the run:
the server's callback (its thread) and the browser's renderer process (Chrome's ProcessTime).
Prints one line and writes out/panel_latency.json with every run, the medians and the load
average.  The target: <= 1 s.  On a loaded machine the wall time is the load's figure;
the CPU seconds are what it is on an idle one.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

import panel_browser  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "panel_latency.json")
    args = ap.parse_args()
    why = panel_browser.available()
    if why:
        print(f"panel latency: not measured: {why}")
        return 1
    before = os.getloadavg()[0]
    result = panel_browser.latency(args.runs)
    result.update(target_ms=1000.0, load_average_1min=[before, os.getloadavg()[0]], cores=os.cpu_count())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"panel: Run to plots drawn (fig16, 3 variants x 12 s): median {result['median_ms']:.0f} ms, "
          f"max {result['max_ms']:.0f} ms over {args.runs} runs (target <= 1000 ms; load average "
          f"{before:.1f} on {os.cpu_count()} cores); CPU per run {result['cpu_s']:.2f} s "
          f"(server {result['server_cpu_s']:.2f} s + browser {result['browser_cpu_s']:.2f} s) "
          f"-> {args.out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
