"""The servo states' start values, declared once with their layouts, and the C that sets them.

A state is declared as rows (name, unit, initial), n values each unless declared scalar, in
the spirit of SymForce's Values: an entry carries its name, size, unit and start value, and
everything else is written from it -- the offsets (layout()), the manifest, the header's
offset macros and <robot>_init.c, the only code that sets start values:

    void <r>_controller_init(casadi_real* xc);
        controller_step's state before its first tick (control_laws.STATE)
    void <r>_ftc_tick_init(const casadi_real* y, const casadi_real* qd, casadi_real* s);
        ftc_tick's state before its first tick (ftc_tick.STATE): y the 2 NQ first readings
        [primary, backup], qd the NQ measured velocities (NULL: 0, the arm at rest)

ftc_core.simulate (through ctypes) and the example firmware's law_reset call them.  `initial`
is a number, or one of INITIAL_SOURCES: what the firmware has at its first tick.  The C is
heap-free C99 through the maths prelude (c_math): in a float build every constant is float.
"""
from __future__ import annotations

import math

from . import c_math

# initial value -> (C expression of joint i, meaning)
# (an observer must start finite: a NaN there would stay for good, so a non-finite first
# reading gives way to the other encoder's, and to 0 when neither is finite; the tick then
# judges the readings as at any tick)
INITIAL_SOURCES = {
    "primary": (None, "the first primary reading (the backup's if it is not finite, else 0)"),
    "backup": (None, "the first backup reading (the primary's if it is not finite, else 0)"),
    "velocity": ("(qd && isfinite(qd[i])) ? qd[i] : 0.0",
                 "the measured velocity (0 without a finite one: at rest)"),
}
FIRST_READING = ("/* an encoder's first reading when finite, else the other encoder's, else 0 */\n"
                 "static casadi_real ftc_first_reading(casadi_real own, casadi_real other) {\n"
                 "  return isfinite(own) ? own : isfinite(other) ? other : 0.0;\n"
                 "}\n")
FUNCTIONS = {  # short name: (C parameters, doc)
    "controller_init": ("casadi_real* xc", "controller_step's state xc (NC) before its first tick: "
                        "each entry's declared start value (manifest controller.state_layout)"),
    "ftc_tick_init": ("const casadi_real* y, const casadi_real* qd, casadi_real* s",
                      "ftc_tick's state s (NS) before its first tick from the first readings y (2 NQ, "
                      "[primary, backup]) and measured velocities qd (NQ; NULL: 0): each entry's declared "
                      "start value (manifest controller.tick.state)"),
}


def _initial(where: str, name: str, initial):
    if isinstance(initial, str):
        if initial not in INITIAL_SOURCES:
            raise ValueError(f"{where}: state entry {name!r}: initial {initial!r} is not "
                             f"{', '.join(INITIAL_SOURCES)} or a number")
        return initial
    if isinstance(initial, bool) or not isinstance(initial, (int, float)) or not math.isfinite(initial):
        raise ValueError(f"{where}: state entry {name!r}: initial {initial!r} is not a finite number")
    return float(initial)


def layout(where: str, rows, n: int, sizes: dict | None = None) -> list[dict]:
    """The entries of a state declared as (name, unit, initial) rows, n values each (`sizes`: a
    row's own size, e.g. one per friction state); `where` names the declaration in errors."""
    out, offset, seen = [], 0, set()
    sizes = sizes or {}
    for name, unit, initial in rows:
        if name in seen:
            raise ValueError(f"{where}: state entry {name!r} declared twice")
        seen.add(name)
        size = sizes.get(name, n)
        if size != n and isinstance(initial, str):
            raise ValueError(f"{where}: state entry {name!r}: initial {initial!r} needs one value per joint")
        out.append({"name": name, "offset": offset, "size": size, "unit": unit,
                    "initial": _initial(where, name, initial)})
        offset += size
    return out


def size(entries: list[dict]) -> int:
    return entries[-1]["offset"] + entries[-1]["size"] if entries else 0


def _value(prefix: str, initial) -> str:
    if isinstance(initial, float):
        return repr(initial)
    if initial in ("primary", "backup"):
        own, other = "y[i]", f"y[{prefix.upper()}_NQ + i]"
        return f"ftc_first_reading({own}, {other})" if initial == "primary" else f"ftc_first_reading({other}, {own})"
    return INITIAL_SOURCES[initial][0]


def _note(initial) -> str:
    return "" if isinstance(initial, float) else f"  /* {INITIAL_SOURCES[initial][1]} */"


def _other_rows(prefix: str, array: str, macro: str, entries: list[dict], n: int, nz: int) -> list[str]:
    """The rows of nz values (one per friction state) when nz != n: a loop of their own."""
    up = prefix.upper()
    rows = [e for e in entries if e["size"] != n]
    if any(e["size"] != nz for e in rows):
        raise ValueError(f"{prefix}: a state row of {rows[0]['size']} values is neither NQ ({n}) nor NZ ({nz})")
    if not rows:
        return []
    return ([f"  for (i = 0; i < {up}_NZ; ++i) {{"]
            + [f"    {array}[{up}_{macro}_{e['name'].upper()} + i] = {_value(prefix, e['initial'])};" for e in rows]
            + ["  }"])


def _controller(prefix: str, entries: list[dict], n: int, nz: int) -> list[str]:
    up = prefix.upper()
    lines = [f"/* {FUNCTIONS['controller_init'][1]}. */",
             f"void {prefix}_controller_init({FUNCTIONS['controller_init'][0]}) {{",
             "  casadi_int i;",
             f"  for (i = 0; i < {up}_NQ; ++i) {{"]
    for e in entries:
        if isinstance(e["initial"], str):
            raise ValueError(f"codegen/control_laws.py: state entry {e['name']!r}: the controller's start "
                             "values are numbers (controller_init has no inputs)")
        if e["size"] == n:
            lines.append(f"    xc[{up}_C_{e['name'].upper()} + i] = {_value(prefix, e['initial'])};")
    return lines + ["  }"] + _other_rows(prefix, "xc", "C", entries, n, nz) + ["}", ""]


def _tick(prefix: str, n: int, nz: int, entries: list[dict], law: list[dict]) -> list[str]:
    """The tick's init: the law's part of its state is the controller's (controller_init)."""
    up = prefix.upper()
    names = [e["name"] for e in entries]
    start = names.index(law[0]["name"])
    if names[start:start + len(law)] != [e["name"] for e in law] or \
            any(entries[start + k]["offset"] - entries[start]["offset"] != e["offset"] for k, e in enumerate(law)):
        raise ValueError("codegen/ftc_tick.py: STATE must hold control_laws.STATE in one piece, in its order")
    own = entries[:start] + entries[start + len(law):]
    lines = [f"/* {FUNCTIONS['ftc_tick_init'][1]}. */",
             f"void {prefix}_ftc_tick_init({FUNCTIONS['ftc_tick_init'][0]}) {{",
             "  casadi_int i;",
             f"  for (i = 0; i < {up}_NQ; ++i) {{"]
    lines += [f"    s[{up}_S_{e['name'].upper()} + i] = {_value(prefix, e['initial'])};{_note(e['initial'])}"
              for e in own if e["size"] == n]
    lines += ["  }"] + _other_rows(prefix, "s", "S", own, n, nz)
    lines += [f"  {prefix}_controller_init(s + {up}_S_{law[0]['name'].upper()});  "
              f"/* the law's state [{', '.join(e['name'] for e in law)}] */", "}", ""]
    return lines


def prototypes(prefix: str, meta: dict) -> list[str]:
    if "controller" not in meta:
        return []
    return [f"/* {doc} */\nvoid {prefix}_{short}({params});" for short, (params, doc) in FUNCTIONS.items()]


def header_offsets(prefix: str, entries: list[dict]) -> list[str]:
    """The controller state's offset macros <R>_C_<NAME>."""
    up = prefix.upper()
    return [f"#define {up}_C_{e['name'].upper()} {e['offset']}  /* {e['size']} x {e['unit']} */" for e in entries]


def source(prefix: str, meta: dict) -> str | None:
    """<prefix>_init.c (after the banner), or None without a controller."""
    if "controller" not in meta:
        return None
    ctrl = meta["controller"]
    n, nz = meta["nq"], meta["nz"]
    code = "\n".join([f'#include "{prefix}.h"', "", FIRST_READING] + _controller(prefix, ctrl["state_layout"], n, nz)
                     + _tick(prefix, n, nz, ctrl["tick"]["state"], ctrl["state_layout"]))
    code = c_math.portable(code)
    return c_math.prelude(prefix, code) + code


def source_name(prefix: str) -> str:
    return f"{prefix}_init.c"


def manifest(prefix: str, meta: dict) -> dict:
    """The manifest's `init`: each init function (symbol, source, signature, doc) and what the
    layouts' `initial` names mean."""
    if "controller" not in meta:
        return {}
    return {"functions": {short: {"symbol": f"{prefix}_{short}", "source": source_name(prefix), "doc": doc,
                                  "signature": f"void {prefix}_{short}({params})"}
                          for short, (params, doc) in FUNCTIONS.items()},
            "sources": {k: doc for k, (_, doc) in INITIAL_SOURCES.items()}}
