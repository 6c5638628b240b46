"""codegen/exp_polynomial.py: the controllers' e^x, x <= 0, as the generated C computes it, in a
double and in a float build, against numpy's exp; and the firmware functions call no libm exp."""
import ctypes
import subprocess

import numpy as np
import pytest
import sympy as sp

from codegen import c_math
from codegen.exp_polynomial import MAX_ERROR, polynomial_exp
from codegen.export import casadi_c, hoist_io, select_min_max, to_casadi
from codegen.program import Program
from conftest import ROOT

FLOAT_ERROR = 4.5e-7  # measured 3.9e-7: float rounding, 8x through the squarings (expf: 1.4e-7)


def _exp_in_c(tmp_path, real: str):
    """polynomial_exp as generated C, built with casadi_real = real, vectorised by a loop."""
    prog = Program("pexp", "")
    x = prog.input("x", 1, "1", "")
    prog.output("y", sp.Matrix([polynomial_exp(x[0])]), "1", "")
    function = to_casadi(prog, "t")
    code = c_math.portable(hoist_io(select_min_max(casadi_c(function)[0])))
    loop = (f"\nvoid many(const casadi_real* x, casadi_real* y, int count) {{\n"
            f"  int k; for (k = 0; k < count; ++k) {{ const casadi_real* arg[1]; casadi_real* res[1];\n"
            f"    arg[0] = x + k; res[0] = y + k; {function.name()}(arg, res, 0, 0, 0); }}\n}}\n")
    source, lib = tmp_path / f"pexp_{real}.c", tmp_path / f"pexp_{real}.so"
    source.write_text(c_math.prelude("t", code) + code + loop)
    subprocess.run(["gcc", "-std=c99", "-O2", f"-Dcasadi_real={real}", "-shared", "-fPIC", str(source),
                    "-o", str(lib), "-lm"], check=True)
    many = ctypes.CDLL(str(lib)).many
    dtype = np.float64 if real == "double" else np.float32

    def evaluate(values: np.ndarray) -> np.ndarray:
        xs = np.ascontiguousarray(values, dtype=dtype)
        ys = np.empty_like(xs)
        many(xs.ctypes.data_as(ctypes.c_void_p), ys.ctypes.data_as(ctypes.c_void_p), ctypes.c_int(xs.size))
        return ys
    return evaluate


@pytest.mark.parametrize("real, bound", [("double", MAX_ERROR), ("float", FLOAT_ERROR)])
def test_the_generated_exp_is_within_its_bound_of_numpys(tmp_path, real, bound):
    """Over x in [-60, 0] (a million points, both ends and the clamp): within MAX_ERROR (2.1e-9,
    the clamp's e^-20) in double and FLOAT_ERROR in float, of numpy's exp of the same
    argument; 1 at 0 to the bound, and never negative."""
    evaluate = _exp_in_c(tmp_path, real)
    x = np.concatenate([np.linspace(-60.0, 0.0, 1_000_001), [-20.0, -19.999, -20.001, -1e-300, 0.0]])
    y = evaluate(x)
    x_as_given = x.astype(np.float32).astype(float) if real == "float" else x
    error = np.abs(y.astype(float) - np.exp(x_as_given))
    assert error.max() <= bound
    assert error.max() >= bound / 10                       # the bound is near what is measured
    assert abs(float(evaluate(np.array([0.0]))[0]) - 1.0) <= bound
    assert (y >= 0).all()


@pytest.mark.parametrize("function", ["ftc_tick", "controller_step"])
def test_the_firmware_functions_call_no_libm_exp(function):
    """The tick and the controller step evaluate their Stribeck curves by polynomial_exp; the
    plant step keeps libm's (it is the truth the controllers are measured against)."""
    source = (ROOT / "generated" / "ed7220c" / f"ed7220c_{function}.c").read_text()
    assert "FTC_EXP(" not in source
    assert "FTC_EXP(" in (ROOT / "generated" / "ed7220c" / "ed7220c_plant_step.c").read_text()
