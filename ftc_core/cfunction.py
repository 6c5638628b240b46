"""One generated C function, called through ctypes with preallocated buffers.

The manifest gives each function's inputs and outputs (name, shape, unit); the C
signature is CasADi's f(const double** arg, double** res, int* iw, double* w, int mem).
Inputs are checked (shape, finiteness) with the argument named in the error, copied
into fixed buffers, and outputs are returned as fresh arrays.  A leading batch axis
on the first input calls the generated <name>_batch loop instead: one C call for many
points.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

_F = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                      ctypes.c_void_p, ctypes.c_int)
_FB = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p,
                       ctypes.c_void_p, ctypes.c_void_p)


def _shape(entry: dict) -> tuple[int, ...]:
    rows, cols = entry["shape"]
    return (rows,) if cols == 1 else (rows, cols)


def check_input(name: str, value, shape: tuple[int, ...], batch: bool = False,
                finite: bool = True) -> np.ndarray:
    """value as float64 of `shape` (or (k, *shape) when batch), all finite, else ValueError."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"argument '{name}': not numeric") from None
    if shape == (1,) and arr.ndim == (1 if batch else 0):
        arr = arr.reshape(arr.shape + (1,))
    want = ("k",) + shape if batch else shape
    if arr.shape[batch:] != shape or arr.ndim != len(want):
        raise ValueError(f"argument '{name}': expected shape {want}, got {arr.shape}")
    if finite and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        index = tuple(int(i) for i in bad)
        raise ValueError(f"argument '{name}': non-finite value {arr[index]} at index {index}")
    return arr


class CFunction:
    def __init__(self, lib: ctypes.CDLL, name: str, entry: dict):
        self.name = name
        self.doc = entry["doc"]
        self.inputs = [(p["name"], _shape(p)) for p in entry["inputs"]]
        self._finite = [not p.get("nonfinite_ok", False) for p in entry["inputs"]]
        self.outputs = [(p["name"], _shape(p)) for p in entry["outputs"]]
        work = entry["work"]
        self._fn = _F((name, lib))
        self._batch = _FB((name + "_batch", lib))
        sizes = [int(np.prod(s)) for _, s in self.inputs]
        self._inbuf = np.zeros(sum(sizes))           # all inputs, contiguous: one finiteness sum
        offsets = np.cumsum([0] + sizes)
        self._in = [self._inbuf[a:b] for a, b in zip(offsets[:-1], offsets[1:])]
        self._views = [buf.reshape(shape) if shape != (1,) else buf.reshape(())
                       for buf, (_, shape) in zip(self._in, self.inputs)]
        self._out = [np.zeros(int(np.prod(s))) for _, s in self.outputs]
        self._iw = np.zeros(max(work["iw"], 1), dtype=np.int32)
        self._w = np.zeros(max(work["w"], 1))
        self._arg = (ctypes.c_void_p * max(work["arg"], 1))(*[a.ctypes.data for a in self._in])
        self._res = (ctypes.c_void_p * max(work["res"], 1))(*[r.ctypes.data for r in self._out])
        self._iw_p, self._w_p = self._iw.ctypes.data, self._w.ctypes.data

    def __call__(self, *args):
        """Evaluate at one point, or at k points if the first argument has a leading axis."""
        if len(args) != len(self.inputs):
            raise TypeError(f"{self.name} takes {len(self.inputs)} arguments "
                            f"({', '.join(n for n, _ in self.inputs)}), got {len(args)}")
        first = np.asarray(args[0])
        if first.ndim == len(self.inputs[0][1]) + 1:
            return self.batch(*args)
        for view, (name, shape), value in zip(self._views, self.inputs, args):
            if np.shape(value) != view.shape and not (view.shape == () and np.shape(value) == (1,)):
                check_input(name, value, shape)      # raises, naming the argument
            try:
                view[...] = value
            except (TypeError, ValueError):
                check_input(name, value, shape)
                raise
        if not math.isfinite(self._inbuf.sum()):     # NaN/Inf anywhere makes the sum non-finite
            for (name, shape), value, finite in zip(self.inputs, args, self._finite):
                check_input(name, value, shape, finite=finite)
        if self._fn(self._arg, self._res, self._iw_p, self._w_p, 0):
            raise RuntimeError(f"{self.name} returned an error")
        outs = [buf.reshape(shape).copy() for buf, (_, shape) in zip(self._out, self.outputs)]
        return outs[0] if len(outs) == 1 else tuple(outs)

    def batch(self, *args):
        """k points in one C call; inputs of shape (k, ...), scalars may be shared."""
        count = np.asarray(args[0]).shape[0]
        ins = []
        for (name, shape), value, finite in zip(self.inputs, args, self._finite):
            arr = np.asarray(value, dtype=np.float64)
            if arr.ndim == len(shape) - (shape == (1,)) :
                arr = np.broadcast_to(arr.reshape(shape), (count,) + shape)
            arr = check_input(name, arr, shape, batch=True, finite=finite)
            if arr.shape[0] != count:
                raise ValueError(f"argument '{name}': batch of {arr.shape[0]}, expected {count}")
            ins.append(np.ascontiguousarray(arr))
        outs = [np.empty((count,) + shape) for _, shape in self.outputs]
        arg = (ctypes.c_void_p * len(ins))(*[a.ctypes.data for a in ins])
        res = (ctypes.c_void_p * len(outs))(*[o.ctypes.data for o in outs])
        if self._batch(count, arg, res, self._iw_p, self._w_p):
            raise RuntimeError(f"{self.name}_batch returned an error")
        return outs[0] if len(outs) == 1 else tuple(outs)
