"""Fault campaigns: detection statistics over many randomized runs of the firmware tick.

    spec.py     the SPEC.toml file -> a validated Campaign (errors: one line, file and field)
    draw.py     run i of a campaign from (seed, i) alone: fault, motion, noise seed, model error
    execute.py  one batch of runs -> result rows (the C loop, its comparison twins, the metrics)
    metrics.py  the per-run metrics (the table in its docstring)
    store.py    DIR/runs.parquet written in parts as batches finish; what --resume skips
    runner.py   batches on the local cores or on a Dask cluster, with a progress bar
    summary.py  summary.json from the rows, and the README's table
    report.py   the self-contained report.html
"""
