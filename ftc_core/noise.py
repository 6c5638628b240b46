"""Encoder and velocity noise from a seed, drawn by the generated C (<robot>_normal_fill).

The generator is documented in the manifest (`sim.noise`) and in codegen/c_sim.py:
xoshiro256** seeded through splitmix64, each deviate an Irwin-Hall sum of twelve 16-bit
uniforms scaled to unit variance.  It uses only integer operations and exact additions, so a
seed gives the same noise on every host, whatever its numpy or libm.  `reference_normals` is a
pure-Python copy of the algorithm, for tests and for anyone checking the C.

Streams: each kind of noise of a run has its own stream number, so that changing one
standard deviation never changes another signal's noise.
"""
from __future__ import annotations

import ctypes
import math

import numpy as np

STREAM_POSITION = 0      # closed loop: position-sensor noise
STREAM_VELOCITY = 1      # closed loop: velocity-measurement noise
STREAM_ENCODERS = 2      # firmware-tick loop: both encoders of every joint
_MASK = (1 << 64) - 1
_SCALE = 1.0 / math.sqrt(65536.0**2 - 1.0)


def check_seed(seed) -> int:
    """A seed is an integer in [0, 2^64)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= _MASK:
        raise ValueError(f"argument 'seed': must be an integer in [0, 2^64), got {seed!r}")
    return int(seed)


def normals(lib, prefix: str, seed: int, stream: int, rows: int, std) -> np.ndarray:
    """(rows, cols) noise std[c] * z from the generated <prefix>_normal_fill."""
    std = np.ascontiguousarray(np.atleast_1d(np.asarray(std, dtype=float)))
    if not std.any():                  # no noise: zeros, without drawing (std * z would be +-0)
        check_seed(seed)
        return np.zeros((rows, std.size))
    out = np.empty((rows, std.size))
    fill = getattr(lib, f"{prefix}_normal_fill")   # attribute access caches it: argtypes set once
    if fill.argtypes is None:
        fill.restype = ctypes.c_int
        fill.argtypes = [ctypes.c_ulonglong, ctypes.c_ulonglong, ctypes.c_int, ctypes.c_int,
                         ctypes.c_void_p, ctypes.c_void_p]
    if rows and fill(check_seed(seed), stream, rows, std.size, std.ctypes.data, out.ctypes.data):
        raise RuntimeError(f"{prefix}_normal_fill returned an error")
    return out


def _splitmix64(x: int) -> tuple[int, int]:
    x = (x + 0x9E3779B97F4A7C15) & _MASK
    z = x
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
    return x, z ^ (z >> 31)


def _rotl(x: int, k: int) -> int:
    return ((x << k) | (x >> (64 - k))) & _MASK


def reference_normals(seed: int, stream: int, count: int) -> list[float]:
    """The first `count` unit deviates of (seed, stream), in pure Python."""
    x, z = _splitmix64(check_seed(seed))
    x = z ^ stream
    s = []
    for _ in range(4):
        x, z = _splitmix64(x)
        s.append(z)
    out = []
    for _ in range(count):
        total = 0
        for _ in range(3):
            result = (_rotl((s[1] * 5) & _MASK, 7) * 9) & _MASK
            t = (s[1] << 17) & _MASK
            s[2] ^= s[0]
            s[3] ^= s[1]
            s[1] ^= s[2]
            s[0] ^= s[3]
            s[2] ^= t
            s[3] = _rotl(s[3], 45)
            total += sum((result >> (16 * lane)) & 0xFFFF for lane in range(4))
        out.append((float(total) - 393210.0) * _SCALE)
    return out
