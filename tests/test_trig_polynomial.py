"""codegen/trig_polynomial.py: the tick's sin and cos, as the generated C computes them, in a
double and in a float build, against numpy's; and the tick calls no libm sin or cos."""
import numpy as np
import pytest

from codegen.trig_polynomial import MAX_ERROR, sin_cos
from conftest import ROOT
from scalar_c import scalar_function_in_c

# measured 9.0e-7 (5.8e-7 within +-pi): rounding in the Horner steps and in x - 2 pi k (sinf: 6e-8)
FLOAT_ERROR = 1.2e-6


def _sin_cos_in_c(tmp_path, real: str):
    """sin_cos as generated C, built with casadi_real = real: evaluate(x) -> [[sin, cos], ...]."""
    return scalar_function_in_c(tmp_path, "ptrig", sin_cos, real)


@pytest.mark.parametrize("real, bound", [("double", MAX_ERROR), ("float", FLOAT_ERROR)])
def test_the_generated_sin_and_cos_are_within_their_bound_of_numpys(tmp_path, real, bound):
    """Over x in [-4 pi, 4 pi] (a million points, the turns' edges k pi +- 1 ulp-ish, 0): within
    MAX_ERROR (1.2e-10, cos's fit) in double and FLOAT_ERROR in float of numpy's sin and cos of the
    same argument, and the bounds are near what is measured."""
    evaluate = _sin_cos_in_c(tmp_path, real)
    edges = np.array([k * np.pi + e for k in range(-4, 5) for e in (-1e-9, 0.0, 1e-9)])
    x = np.concatenate([np.linspace(-4 * np.pi, 4 * np.pi, 1_000_001), edges, [-0.0, 1e-300]])
    y = evaluate(x).astype(float)
    x_as_given = x.astype(np.float32).astype(float) if real == "float" else x
    error = np.maximum(np.abs(y[:, 0] - np.sin(x_as_given)), np.abs(y[:, 1] - np.cos(x_as_given)))
    assert error.max() <= bound
    assert error.max() >= bound / 10                       # the bound is near what is measured
    assert np.all(np.abs(y) <= 1 + bound)


def test_far_turns_keep_the_double_error_small(tmp_path):
    """A joint that has turned 100 times (a runaway in simulation): the reduction adds about
    k ulp(2 pi), 2.4e-14 here, so the error stays within twice MAX_ERROR, not the fit's blow-up."""
    evaluate = _sin_cos_in_c(tmp_path, "double")
    x = np.linspace(600.0, 640.0, 100_001)
    y = evaluate(x)
    assert np.abs(y[:, 0] - np.sin(x)).max() <= 2 * MAX_ERROR
    assert np.abs(y[:, 1] - np.cos(x)).max() <= 2 * MAX_ERROR


@pytest.mark.parametrize("real", ["double", "float"])
def test_any_finite_angle_gives_a_sine_and_cosine_within_one(tmp_path, real):
    """Angles up to 1e30 (a fuzzed tick state, a runaway): where x - 2 pi k is rounding error the
    clamp keeps r in the fits' interval, so both values stay finite and within [-1, 1] to the
    fits' error, as libm's do; without it the float build overflowed at 1e15."""
    evaluate = _sin_cos_in_c(tmp_path, real)
    x = np.concatenate([s * np.geomspace(1e6, 1e30, 10_001) for s in (1, -1)])
    y = evaluate(x).astype(float)
    assert np.isfinite(y).all() and np.abs(y).max() <= 1 + 1e-9


def test_the_tick_calls_no_libm_sin_or_cos():
    """The tick takes its sines and cosines from sin_cos; the plant step keeps libm's (it is the
    truth the controllers are measured against)."""
    source = (ROOT / "generated" / "ed7220c" / "ed7220c_ftc_tick.c").read_text()
    assert "FTC_SIN(" not in source and "FTC_COS(" not in source and "FTC_FLOOR(" in source
    plant = (ROOT / "generated" / "ed7220c" / "ed7220c_plant_step.c").read_text()
    assert "FTC_SIN(" in plant and "FTC_COS(" in plant
