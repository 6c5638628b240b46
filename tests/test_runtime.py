"""ftc_core: argument checking, caching, and the promise not to import SymPy or CasADi."""
import shutil
import subprocess
import sys

import numpy as np
import pytest

import ftc_core
from ftc_core.build import BuildError, shared_library
from conftest import ROOT


@pytest.mark.parametrize("call, argument", [
    (lambda r: r.mass_matrix(np.zeros(4)), "q"),
    (lambda r: r.mass_matrix([0, 0, np.nan, 0, 0]), "q"),
    (lambda r: r.mass_matrix("five"), "q"),
    (lambda r: r.coriolis_matrix(np.zeros(5), np.zeros(6)), "qd"),
    (lambda r: r.forward_dynamics(np.zeros(5), np.zeros(5), [0, 0, np.inf, 0, 0], np.zeros(5)), "tau"),
    (lambda r: r.friction(np.zeros(5), np.full(5, -np.inf)), "z"),
    (lambda r: r.plant_step(np.zeros(15), np.zeros(5), np.nan), "dt"),
    (lambda r: r.plant_step(np.zeros(14), np.zeros(5), 1e-3), "x"),
    (lambda r: r.rollout(np.zeros(15), np.zeros((10, 4)), 1e-3), "tau"),
    (lambda r: r.rollout(np.zeros(15), np.zeros((10, 5)), -1e-3), "dt"),
    (lambda r: r.mass_matrix(np.full((3, 5), np.nan)), "q"),
])
def test_bad_arguments_raise_value_error_naming_the_argument(robot, call, argument):
    with pytest.raises(ValueError, match=f"argument '{argument}'"):
        call(robot)


def test_outputs_are_fresh_arrays(robot):
    a = robot.mass_matrix(np.zeros(5))
    a[0, 0] = 99.0
    assert robot.mass_matrix(np.zeros(5))[0, 0] != 99.0


def test_attributes(robot):
    assert robot.n == 5 and robot.nx == 15
    assert robot.joint_names == ("waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll")
    np.testing.assert_array_equal(robot.limits.tau_max, [15, 40, 20, 5, 2])
    assert np.all(robot.limits.q_min < robot.limits.q_max)


def test_library_is_cached_by_source_hash(robot, tmp_path, monkeypatch):
    monkeypatch.setenv("FTC_CORE_CACHE", str(tmp_path))
    first = shared_library(robot.folder)
    mtime = first.stat().st_mtime_ns
    assert shared_library(robot.folder) == first and first.stat().st_mtime_ns == mtime


def test_a_translation_unit_that_does_not_compile_is_named(robot, tmp_path, monkeypatch):
    """The units compile in separate compiler processes; the error names the one that failed."""
    monkeypatch.setenv("FTC_CORE_CACHE", str(tmp_path / "cache"))
    folder = tmp_path / "ed7220c"
    shutil.copytree(robot.folder, folder)
    unit = folder / "ed7220c_gravity.c"
    unit.write_text(unit.read_text() + "\nthis is not C;\n")
    with pytest.raises(BuildError, match=r"ed7220c_gravity\.c") as error:
        shared_library(folder)
    assert "this is not C" in str(error.value) and not list((tmp_path / "cache").glob("*.so"))


def test_load_by_folder_path_and_unknown_robot(robot):
    assert ftc_core.load(robot.folder).name == "ed7220c"
    with pytest.raises(FileNotFoundError, match="python -m codegen"):
        ftc_core.load("no_such_robot")


def test_runtime_imports_neither_sympy_nor_casadi():
    code = ("import sys, numpy as np, ftc_core; r = ftc_core.load('ed7220c'); "
            "r.rollout(r.state(np.zeros(5)), np.zeros((10, 5)), 1e-3); "
            "print(sorted(m for m in ('sympy', 'casadi') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
