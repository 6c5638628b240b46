"""Controller parameters: the vectors the generated controller_step and ftc_tick read, by name.

ControllerParams and TickParams are not typed here: they are built, when this module is
imported, from the parameter layouts of the manifest (controller.params and
controller.tick.params, declared once in codegen/control_laws.py and codegen/tick_state.py).
Each entry (name, size, unit, doc) becomes a field: an array of one value per joint where the
entry is per joint, a scalar where it is per robot (bool for the unit "0/1", int for "ticks",
float otherwise), documented with the entry's meaning and unit.  The layouts come from a built-in
model's manifest (every model has the same names; `vector` checks that the robot's layout is the
one the class was built from, so a model of another codegen is refused in one line).

Each entry also carries, from its declaration, whether it is per joint or per robot ("per"),
its default (the flags'; the gains' come from design.gains_for_bandwidth, the tick's from
design.tick_params) and the bounds `vector` checks (what the Lyapunov proof, the projections and
the tick assume).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, make_dataclass, replace

import numpy as np

from . import locate

_SCALAR_TYPES = {"0/1": bool, "ticks": int}      # by unit; any other unit: float
_BOUND_TEXT = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
REQUIRED = object()                               # an entry without a default

@dataclass(frozen=True)
class Entry:
    """One parameter of a layout, as the runtime reads it from the manifest."""

    name: str
    unit: str
    doc: str
    per_joint: bool               # nq values (an array field), else one (a scalar field)
    kind: type                    # the field's type: np.ndarray, or bool / int / float
    default: object = REQUIRED
    bounds: dict = field(default_factory=dict)   # {"gt" | "ge" | "lt" | "le": value}


def reference_manifest() -> tuple[dict, str]:
    """(manifest, where) of the built-in model the parameter classes are built from."""
    root = locate.model_roots()[-1]
    for path in sorted(root.glob("*/manifest.json")):
        return json.loads(path.read_text()), str(path)
    raise RuntimeError(f"ftc_core.controller: no built-in model in {root} to read the parameter layouts "
                       "(controller.params) from")


def entries_of(layout: list[dict], nq: int, where: str) -> tuple[Entry, ...]:
    """The runtime's view of a manifest parameter layout."""
    out = []
    for e in layout:
        per_joint = e.get("per") == "joint"
        if e["size"] != (nq if per_joint else 1) or e.get("per") not in ("joint", "robot"):
            raise ValueError(f"{where}: parameter '{e['name']}': size {e['size']} per {e.get('per')!r} "
                             f"(a model of another codegen: regenerate it)")
        default = e.get("default", REQUIRED)
        kind = np.ndarray if per_joint else _SCALAR_TYPES.get(e["unit"], float)
        if default is not REQUIRED and not per_joint:
            default = kind(default)
        out.append(Entry(e["name"], e["unit"], e["doc"], per_joint, kind, default,
                         dict(e.get("bounds", {}))))
    return tuple(out)


def _doc_lines(entries) -> list[str]:
    lines = []
    for e in entries:
        shape = "ndarray, (n,)" if e.per_joint else e.kind.__name__
        default = "" if e.default is REQUIRED else f", optional (default {e.default!r})"
        bounds = "".join(f", {_BOUND_TEXT[k]} {v:g}" for k, v in e.bounds.items())
        lines += [f"{e.name} : {shape}{default}", f"    {e.doc} [{e.unit}{bounds}]"]
    return lines


class _Packer:
    """Packs a parameter object into a layout's vector, checking every value: size, finiteness and
    bounds, vectorised over the whole vector (the arrays of bounds are made once per layout)."""

    def __init__(self, entries: tuple[Entry, ...], layout: list[dict], labels: list[str], where: str):
        names = [e["name"] for e in layout]
        if names != [e.name for e in entries]:
            built = [e.name for e in entries]
            extra, missing = sorted(set(names) - set(built)), sorted(set(built) - set(names))
            differ = f"extra {extra}, missing {missing}" if extra or missing else "another order"
            raise ValueError(f"manifest {where}: {differ} against the layout ftc_core's parameters were built from "
                             f"({_WHERE}): a model of another codegen, regenerate it")
        self.layout, self.entries, self.labels = layout, entries, labels
        self.sizes = [e["size"] for e in layout]
        self.size = sum(self.sizes)
        self.starts = np.cumsum([0] + self.sizes[:-1])
        if any(e["offset"] != s for e, s in zip(layout, self.starts)):
            raise ValueError(f"{where}: parameter offsets are not consecutive")
        limit = {k: np.full(self.size, np.inf if k in ("lt", "le") else -np.inf) for k in _BOUND_TEXT}
        for entry, start, size in zip(entries, self.starts, self.sizes):
            for k, v in entry.bounds.items():
                limit[k][start:start + size] = v
        self.gt, self.ge, self.lt, self.le = (limit[k] for k in ("gt", "ge", "lt", "le"))

    def pack(self, values: list) -> np.ndarray:
        parts = [np.asarray(v, dtype=float).reshape(-1) for v in values]
        if any(part.size != size for part, size in zip(parts, self.sizes)):
            self._fail(values, parts)
        p = np.concatenate(parts)
        if not (np.isfinite(p).all() and (p > self.gt).all() and (p >= self.ge).all() and (p < self.lt).all()
                and (p <= self.le).all()):
            self._fail(values, parts)
        return p

    def _fail(self, values, parts):
        """Raise the one-line error of the first entry that is wrong."""
        for entry, label, value, part, size in zip(self.entries, self.labels, values, parts, self.sizes):
            if part.size != size or not np.all(np.isfinite(part)):
                raise ValueError(f"{label} parameter '{entry.name}': expected {size} finite values, got {part}")
            for k, v in entry.bounds.items():
                ok = {"gt": part > v, "ge": part >= v, "lt": part < v, "le": part <= v}[k]
                if not np.all(ok):
                    raise ValueError(f"{label} parameter '{entry.name}': must be {_BOUND_TEXT[k]} {v:g}, got {value}")
        raise AssertionError("unreachable")          # pragma: no cover


def _packer(cls, layout: list[dict]) -> _Packer:
    """The class's packer for `layout` (a robot's manifest list), made once per layout."""
    packer = cls._packers.get(id(layout))
    if packer is None or packer.layout is not layout:
        if len(cls._packers) >= 64:
            cls._packers.clear()
        packer = cls._packers[id(layout)] = _Packer(cls._entries, layout, cls._labels, cls._where)
    return packer


_WITH_DOC = """A copy with some fields changed.

    Parameters
    ----------
    **changes
        Field names and values; a per-joint field takes a scalar (broadcast to every joint) or n values.

    Returns
    -------
    The same class, frozen like this one.
    """


def _with(self, **changes):
    """replace() with per-joint fields given as scalars or sequences broadcast to n values."""
    n = np.size(getattr(self, next(e.name for e in self._own if e.per_joint)))
    fixed = {k: (np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() if k in self._joint_fields else v)
             for k, v in changes.items()}
    return replace(self, **fixed)


def _make(name: str, doc: str, entries: tuple[Entry, ...], where: str, namespace: dict, first=()) -> type:
    own = tuple(e for e in entries if not any(e.name == c.name for c in getattr(first, "_entries", ())))
    fields = ([("controller", first)] if first else []) + [
        (e.name, e.kind) if e.default is REQUIRED else (e.name, e.kind, field(default=e.default)) for e in own]
    params = "\n".join((["controller : ControllerParams", "    The law's parameters (the layout's first entries)."]
                        if first else []) + _doc_lines(own))
    cls = make_dataclass(name, fields, frozen=True, namespace={
        **namespace, "__doc__": f"{doc}\n\nParameters\n----------\n{params}\n",
        "_entries": entries, "_own": own, "_where": where, "_packers": {},
        "_labels": ["controller" if first and e not in own else "tick" if first else "controller" for e in entries],
        "_joint_fields": frozenset(e.name for e in own if e.per_joint),
        "with_": _with})
    cls.__module__ = __name__                      # (make_dataclass's module= is Python 3.12's)
    cls.with_.__doc__ = _WITH_DOC
    return cls


_MANIFEST, _WHERE = reference_manifest()
_CONTROLLER_ENTRIES = entries_of(_MANIFEST["controller"]["params"], _MANIFEST["nq"], f"{_WHERE} controller.params")
_TICK_ENTRIES = entries_of(_MANIFEST["controller"]["tick"]["params"], _MANIFEST["nq"],
                           f"{_WHERE} controller.tick.params")


def _controller_vector(self, layout: list[dict]) -> np.ndarray:
    """Pack into the generated controller's parameter vector, checking every value: its size,
    finiteness and bounds.

    Parameters
    ----------
    layout : list of dict
        The robot's manifest controller.params (the layout this class was built from).

    Returns
    -------
    ndarray, (param_count,)
        The values in the layout's order, flags as 0/1.
    """
    return _packer(type(self), layout).pack([getattr(self, e.name) for e in self._entries])


ControllerParams = _make(
    "ControllerParams",
    "The control law's parameters, one field per entry of the manifest's controller.params: per-joint "
    "arrays and on/off flags.",
    _CONTROLLER_ENTRIES, "controller.params",
    {"vector": _controller_vector})


def _tick_vector(self, layout: list[dict]) -> np.ndarray:
    """Pack into the firmware tick's parameter vector, checking every value as
    ControllerParams.vector does.

    Parameters
    ----------
    layout : list of dict
        The robot's manifest controller.tick.params: the controller's entries, then the tick's own.

    Returns
    -------
    ndarray, (param_count,)
        The values in the layout's order.
    """
    law = self.controller
    values = [getattr(law, e.name) for e in self._entries[:len(self._entries) - len(self._own)]]
    return _packer(type(self), layout).pack(values + [getattr(self, e.name) for e in self._own])


if [e.name for e in _TICK_ENTRIES[:len(_CONTROLLER_ENTRIES)]] != [e.name for e in _CONTROLLER_ENTRIES]:
    raise ValueError(f"{_WHERE}: controller.tick.params does not start with controller.params")

TickParams = _make(
    "TickParams",
    "Parameters of the firmware tick: the controller's, then observer and isolation ones, one field per "
    "entry of the manifest's controller.tick.params.\n\n"
    "Defaults (design.tick_params): a linear extended-state observer per encoder with its poles at "
    "-80 rad/s, thresholds derived from the encoder resolution and noise (detection, the adaptation "
    "dead zone) and from the model's uncertainty (blame), 5 consecutive blamed ticks (5 ms) to latch an "
    "encoder.  design.tick_params(..., threshold=0.22, observer=\"super_twisting\") is the paper's "
    "configuration.",
    _TICK_ENTRIES, "controller.tick.params",
    {"vector": _tick_vector},
    first=ControllerParams)
