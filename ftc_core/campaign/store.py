"""DIR/runs.parquet: a folder of parquet parts, one per finished batch, and what --resume skips.

A part is written to a temporary name and renamed into place, so a killed campaign leaves
only whole parts: it loses at most the batches in flight.  DIR/campaign.json records what the
parts belong to (the SPEC's text, the seed, the number of runs); --resume refuses parts of a
different campaign.  Any parquet reader takes the folder as one table
(pyarrow.parquet.read_table("DIR/runs.parquet"), pandas.read_parquet, DuckDB).
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from . import metrics
from .spec import CampaignError

TYPES = {"int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "str": pa.string(),
         "list": pa.list_(pa.float64())}


def schema(joint_names) -> pa.Schema:
    return pa.schema([(name, TYPES[kind]) for name, kind in metrics.columns(joint_names)])


class Store:
    def __init__(self, out: Path, joint_names, identity: dict):
        self.out = Path(out)
        self.parts = self.out / "runs.parquet"
        self.schema = schema(joint_names)
        self.identity = identity

    @staticmethod
    def identity_of(spec_path: Path, seed: int, runs: int) -> dict:
        text = Path(spec_path).read_bytes()
        return {"spec": str(spec_path), "spec_sha256": hashlib.sha256(text).hexdigest(), "seed": seed, "runs": runs}

    def check(self, resume: bool) -> None:
        """With resume: DIR must hold this campaign's parts (or none)."""
        marker = self.out / "campaign.json"
        if resume and marker.is_file():
            old = json.loads(marker.read_text())
            for key in ("spec_sha256", "seed"):
                if old.get(key) != self.identity[key]:
                    raise CampaignError("--resume", None, f"{self.out} holds a campaign with another {key.split('_')[0]} "
                                        f"({old.get(key)!r}); use another --out or drop --resume")

    def start(self, resume: bool) -> set[int]:
        """Prepare DIR; returns the run indices already done (resume), else clears old parts."""
        self.check(resume)
        marker = self.out / "campaign.json"
        if not resume and self.parts.exists():
            shutil.rmtree(self.parts)
        self.parts.mkdir(parents=True, exist_ok=True)
        marker.write_text(json.dumps(self.identity, indent=2) + "\n")
        for junk in self.parts.glob(".tmp-*"):
            junk.unlink()
        return self.done_runs() if resume else set()

    def done_runs(self) -> set[int]:
        done = set()
        for part in sorted(self.parts.glob("part-*.parquet")):
            try:
                done.update(pq.read_table(part, columns=["run"]).column("run").to_pylist())
            except (pa.ArrowException, OSError) as exc:      # truncated by hand, or not ours
                reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
                raise CampaignError("--resume", None, f"{part} is not a readable campaign part ({reason}); "
                                    "remove it, or run without --resume") from None
        return done

    def write(self, rows: list[dict]) -> None:
        if not rows:
            return
        table = pa.Table.from_pylist(rows, schema=self.schema)
        first = min(r["run"] for r in rows)
        name = f"part-{first:08d}-{uuid.uuid4().hex[:8]}.parquet"
        tmp = self.parts / f".tmp-{name}"
        pq.write_table(table, tmp)
        os.replace(tmp, self.parts / name)

    def read(self) -> pa.Table:
        parts = sorted(self.parts.glob("part-*.parquet"))
        if not parts:
            return self.schema.empty_table()
        table = pa.concat_tables([pq.read_table(p, schema=self.schema) for p in parts])
        return table.sort_by([("run", "ascending"), ("config", "ascending")])
