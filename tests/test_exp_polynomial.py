"""codegen/exp_polynomial.py: the controllers' e^x, x <= 0, as the generated C computes it, in a
double and in a float build, against numpy's exp; and the firmware functions call no libm exp."""
import numpy as np
import pytest

from codegen.exp_polynomial import MAX_ERROR, polynomial_exp
from conftest import ROOT
from scalar_c import scalar_function_in_c

FLOAT_ERROR = 4.5e-7  # measured 3.9e-7: float rounding, 8x through the squarings (expf: 1.4e-7)


def _exp_in_c(tmp_path, real: str):
    """polynomial_exp as generated C, built with casadi_real = real: evaluate(x) -> e^x."""
    evaluate = scalar_function_in_c(tmp_path, "pexp", lambda prog, x: [polynomial_exp(x)], real)
    return lambda values: evaluate(values)[:, 0]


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
