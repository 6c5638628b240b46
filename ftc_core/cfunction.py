"""Checking one numpy argument of a generated function, for the calls made from Python.

The generated functions themselves are called through the robot's CPython extension
(ftc_core/extension.c), which applies the same rules in C: value as float64 of the
manifest shape (or with a leading batch axis), all finite, else ValueError naming it.
"""
from __future__ import annotations

import numpy as np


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
