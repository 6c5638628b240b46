"""The front panel's fields <-> a scenario table (the dict a scenario TOML file holds).

The page keeps every value as the text the user typed.  `scenario_table(form)` turns the
fields into the table `ftc run` would read from a file: a cell's text is read as a TOML value
("0.3", "[1, 4, 7]", "true"), and kept as a string when it is not one, so the scenario
loader sees what the user typed and answers with its own messages.  A blank cell is left
out (the loader's default).  `form_fields(table)` is the way back, for a loaded file.
`toml_text(table)` is the file the panel saves and validates.
"""
from __future__ import annotations

import json
import math
import re
import tomllib
from ..faults import ACTUATOR, GROWTHS
from ..sensor_faults import ENCODERS, SENSOR

from ..scenario.schema import REFERENCE_TYPES          # the loader's own tables
from ..scenario.variants import VARIANT_KEYS

# the form's plain inputs: top-level keys, then [controller] and [sensing] keys
TOP_FIELDS = ("duration", "dt")
CONTROLLER_FIELDS = ("bandwidth", "threshold", "gamma_rho")
SENSING_FIELDS = ("counts_per_degree", "noise_std", "velocity_noise_std", "seed")
SWITCHES = ("friction", "friction_comp", "adapt_f", "adapt_rho", "sensor_ftc")   # checkboxes
CONTROLLER_SWITCHES = ("friction_comp", "adapt_f", "adapt_rho", "sensor_ftc")

# the tables' columns: reference (one row per joint), faults, variants
REFERENCE_COLUMNS = ("joint", "type") + tuple(dict.fromkeys(
    k for _, keys in REFERENCE_TYPES.values() for k in keys))
FAULT_KINDS = {"actuator": ACTUATOR, "sensor": SENSOR}


def fault_columns() -> tuple:
    """The fault table's columns: the common ones, then every registered kind's fields."""
    return tuple(dict.fromkeys(("type", "id", "joint", "encoder", "kind", "t0", "magnitude")
                               + ACTUATOR.all_fields() + SENSOR.all_fields() + ("t_end",)))


def text_columns() -> set:
    """Columns never read as TOML: names, and the kinds' text fields."""
    return {"joint", "type", "id", "encoder", "kind", "label"} | {
        n for r in FAULT_KINDS.values() for n in r.all_fields() if r.field(n).kind == "text"}


FAULT_COLUMNS = fault_columns()        # as registered when the panel was imported
VARIANT_COLUMNS = VARIANT_KEYS
TEXT_COLUMNS = text_columns()
CHOICES = {"fault type": tuple(FAULT_KINDS), "actuator kind": ACTUATOR.names(),
           "sensor kind": SENSOR.names(), "encoder": ENCODERS, "growth": GROWTHS,
           "reference type": tuple(REFERENCE_TYPES), "switch": ("true", "false")}


def cell_value(text):
    """A cell's text -> its TOML value ("0.3" -> 0.3, "[1, 2]" -> [1.0, 2.0], "on" -> "on");
    None for a blank cell."""
    if text is None:
        return None
    if not isinstance(text, str):
        return text
    text = text.strip()
    if not text:
        return None
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def cell_text(value) -> str:
    """The way back: a TOML value as the text of a cell ('' for None)."""
    if value is None:
        return ""
    if isinstance(value, str):
        return value
    return toml_value(value)


def _row_table(row: dict, columns) -> dict:
    """One table row -> its TOML table: blank cells left out."""
    out = {}
    for key in columns:
        raw = row.get(key)
        value = (raw.strip() or None) if key in text_columns() and isinstance(raw, str) else cell_value(raw)
        if value is not None:
            out[key] = value
    return out


def scenario_table(form: dict) -> dict:
    """The page's fields -> a scenario table.  form: title, robot, loop, switches (the names
    of SWITCHES that are on), focus (joint names), the text of TOP_FIELDS, CONTROLLER_FIELDS
    and SENSING_FIELDS, reference / faults / variants (lists of rows: column -> text) and
    extras (the loaded file's claims and paper, kept as they were)."""
    table = {"title": form.get("title") or "", "robot": form.get("robot") or ""}
    for key in TOP_FIELDS:
        if (value := cell_value(form.get(key))) is not None:
            table[key] = value
    on = set(form.get("switches") or ())
    table["friction"] = "friction" in on
    table["loop"] = form.get("loop") or "tick"
    if form.get("focus"):
        table["focus"] = list(form["focus"])
    controller = {k: v for k in CONTROLLER_FIELDS if (v := cell_value(form.get(k))) is not None}
    controller.update({k: k in on for k in CONTROLLER_SWITCHES})
    table["controller"] = controller
    table["sensing"] = {k: v for k in SENSING_FIELDS if (v := cell_value(form.get(k))) is not None}
    reference = {}
    for row in form.get("reference") or ():
        kind = (row.get("type") or "").strip()
        if kind:            # a blank type: the joint is not listed (it holds 0)
            fields = REFERENCE_TYPES[kind][1] if kind in REFERENCE_TYPES else REFERENCE_COLUMNS[2:]
            reference[row["joint"]] = {"type": kind, **_row_table(row, fields)}
    table["reference"] = reference
    table["faults"] = [_row_table(row, fault_columns()) for row in form.get("faults") or ()]
    table["variants"] = [_row_table(row, VARIANT_COLUMNS) for row in form.get("variants") or ()]
    extras = form.get("extras") or {}
    if claims := kept_claims(extras.get("claims") or [], table["variants"]):
        table["claims"] = claims
    if extras.get("paper"):
        table["paper"] = extras["paper"]
    return table


def kept_claims(claims: list, variants: list) -> list:
    """The loaded file's claims whose variants (and versus) are still in the set-up."""
    labels = {str(v.get("label", "")).strip() for v in variants}
    return [c for c in claims if c.get("variant") in labels and c.get("versus", c.get("variant")) in labels]


def form_fields(table: dict, joints, base: dict) -> dict:
    """A scenario table (a loaded file) -> the page's fields.  joints: the robot's joint
    names; base: the loader's default configuration (loop and SWITCHES) for keys the file
    leaves out."""
    controller, sensing = table.get("controller", {}), table.get("sensing", {})
    config = {**base, **{k: table[k] for k in ("loop", "friction") if k in table},
              **{k: controller[k] for k in CONTROLLER_SWITCHES if k in controller}}
    form = {"title": table.get("title", ""), "robot": table.get("robot", ""), "loop": config["loop"],
            "switches": [k for k in SWITCHES if config[k]], "focus": list(table.get("focus", [])),
            **{k: cell_text(table.get(k)) for k in TOP_FIELDS},
            **{k: cell_text(controller.get(k)) for k in CONTROLLER_FIELDS},
            **{k: cell_text(sensing.get(k)) for k in SENSING_FIELDS}}
    reference = table.get("reference", {})
    form["reference"] = [{"joint": j, **{k: cell_text(v) for k, v in reference.get(j, {}).items()}}
                         for j in joints]
    form["faults"] = [{k: cell_text(v) for k, v in f.items()} for f in table.get("faults", [])]
    form["variants"] = [{k: cell_text(x) for k, x in row.items()} for row in table.get("variants", [])]
    form["extras"] = {k: table[k] for k in ("claims", "paper") if k in table}
    return form


BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")
SECTIONS = ("controller", "sensing", "reference")     # [table] sections; their values inline
ARRAYS = ("faults", "variants", "claims")              # [[array]] sections


def toml_value(value) -> str:
    """One TOML value, inline: strings, booleans, numbers, arrays and tables."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                         "inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)      # a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML value for {type(value).__name__}")


def toml_key(key: str) -> str:
    return key if BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def _lines(table: dict) -> list[str]:
    return [f"{toml_key(k)} = {toml_value(v)}" for k, v in table.items()]


def toml_text(table: dict) -> str:
    """The scenario file of a table (what the panel saves, and what it validates and runs),
    laid out as the shipped ones: scalars, then [controller], [sensing], [reference] (a joint
    per line), [[faults]], [[variants]], [[claims]] and [paper]."""
    later = set(SECTIONS) | set(ARRAYS) | {"paper"}
    out = ["# saved by the ftc front panel (ftc panel)"]
    out += _lines({k: v for k, v in table.items() if k not in later})
    for name in SECTIONS + ARRAYS + ("paper",):
        if name not in table:
            continue
        if name in ARRAYS:
            for entry in table[name]:
                out += ["", f"[[{name}]]"] + _lines(entry)
        else:
            out += ["", f"[{name}]"] + _lines(table[name])
    return "\n".join(out) + "\n"
