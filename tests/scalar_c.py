"""A scalar function of one input as generated C (CasADi, then the toolchain's passes and maths
prelude), built in double or float and vectorised by a loop: how tests measure the
polynomials of codegen/exp_polynomial.py and codegen/trig_polynomial.py as the C computes them."""
from __future__ import annotations

import ctypes
import subprocess

import numpy as np
import sympy as sp

from codegen import c_math
from codegen.export import casadi_c, finished_c, to_casadi
from codegen.program import Program


def scalar_function_in_c(tmp_path, name: str, outputs, real: str):
    """outputs(prog, x) -> the SymPy outputs of x; returns evaluate(xs) -> (len(xs), n_outputs),
    in the build's precision."""
    prog = Program(name, "")
    x = prog.input("x", 1, "1", "")
    values = list(outputs(prog, x[0]))
    prog.output("y", sp.Matrix(values), "1", "")
    function = to_casadi(prog, "t")
    code = finished_c(casadi_c(function)[0])
    width = len(values)
    loop = (f"\nvoid many(const casadi_real* x, casadi_real* y, int count) {{\n"
            f"  int k; for (k = 0; k < count; ++k) {{ const casadi_real* arg[1]; casadi_real* res[1];\n"
            f"    arg[0] = x + k; res[0] = y + {width} * k; {function.name()}(arg, res, 0, 0, 0); }}\n}}\n")
    source, lib = tmp_path / f"{name}_{real}.c", tmp_path / f"{name}_{real}.so"
    source.write_text(c_math.prelude("t", code) + code + loop)
    subprocess.run(["gcc", "-std=c99", "-O2", f"-Dcasadi_real={real}", "-shared", "-fPIC", str(source),
                    "-o", str(lib), "-lm"], check=True)
    many = ctypes.CDLL(str(lib)).many
    dtype = np.float64 if real == "double" else np.float32

    def evaluate(points: np.ndarray) -> np.ndarray:
        xs = np.ascontiguousarray(points, dtype=dtype)
        ys = np.empty(width * xs.size, dtype=dtype)
        many(xs.ctypes.data_as(ctypes.c_void_p), ys.ctypes.data_as(ctypes.c_void_p), ctypes.c_int(xs.size))
        return ys.reshape(-1, width)
    return evaluate
