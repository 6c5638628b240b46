"""The bench's rows: one measured figure each, printed as a markdown table and written as JSON."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Row:
    section: str
    quantity: str
    measured: str
    target: str = "—"
    notes: str = ""
    value: float | None = None      # the measured number, in `unit`, for the JSON
    unit: str = ""
    source: str = "measured here"   # or "quoted: <where from>"


def against(value: float, limit: float) -> str:
    """'0.80x target (ok)' / '1.30x target (MISSED)'."""
    ratio = value / limit
    return f"{ratio:.2f}x target ({'ok' if ratio <= 1 else 'MISSED'})"


def markdown(rows: list[Row]) -> str:
    header = ["#", "quantity", "measured", "target", "source", "ratio / notes"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r.section, r.quantity, r.measured, r.target, r.source, r.notes]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)
