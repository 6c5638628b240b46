"""Shared fixtures: the committed ED-7220C model, its SymPy derivation, and robots
generated on the fly (planar2) into a temporary folder."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import sympy as sp

import ftc_core
from codegen.pipeline import build_programs, generate
from codegen.robot_description import load_robot

ROOT = Path(__file__).resolve().parents[1]
ED7220C_TOML = ROOT / "codegen" / "robots" / "ed7220c.toml"
PLANAR2_TOML = ROOT / "tests" / "robots" / "planar2.toml"


@pytest.fixture(scope="session")
def robot():
    """The committed generated/ed7220c, compiled and loaded."""
    return ftc_core.load("ed7220c")


@pytest.fixture(scope="session")
def planar2(tmp_path_factory):
    out, _ = generate(PLANAR2_TOML, tmp_path_factory.mktemp("generated"))
    return ftc_core.load(out)


class SympyReference:
    """The Lagrangian model evaluated by sympy.lambdify: the reference the C must equal."""

    def __init__(self, toml: Path):
        self.description = load_robot(toml)
        self.model, self.programs = build_programs(self.description)
        n = self.description.n
        self.q = sp.Matrix(sp.symbols(f"q0:{n}", real=True))
        self.qd = sp.Matrix(sp.symbols(f"qd0:{n}", real=True))
        trig = self.model.trig
        to_angles = {**{s: sp.sin(q) for s, q in zip(trig.sin_symbols, self.q)},
                     **{c: sp.cos(q) for c, q in zip(trig.cos_symbols, self.q)}}
        args = [list(self.q), list(self.qd)]
        self._m = sp.lambdify(args, self.model.mass_expr().xreplace(to_angles), "numpy")
        self._c = sp.lambdify(args, self.model.coriolis_expr(self.qd).xreplace(to_angles), "numpy")
        self._g = sp.lambdify(args, self.model.gravity_expr().xreplace(to_angles), "numpy")
        self._p = sp.lambdify(args, self.model.potential_expr().xreplace(to_angles), "numpy")

    def mass_matrix(self, q):
        return np.array(self._m(q, q * 0), dtype=float)

    def coriolis_matrix(self, q, qd):
        return np.array(self._c(q, qd), dtype=float)

    def gravity(self, q):
        return np.array(self._g(q, q * 0), dtype=float).reshape(-1)

    def potential(self, q):
        return float(self._p(q, q * 0))


@pytest.fixture(scope="session")
def reference():
    return SympyReference(ED7220C_TOML)


def random_states(robot, count: int, seed: int):
    """Random (q, qd, z) within the joint limits, speeds up to 1.5 qd_max, z within +-Fs/sigma0."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(robot.limits.q_min, robot.limits.q_max, (count, robot.n))
    qd = rng.uniform(-1.5, 1.5, (count, robot.n)) * robot.limits.qd_max
    fric = robot.manifest["joints"]
    zmax = np.array([j["friction"]["fs"] / j["friction"]["sigma0"] for j in fric])
    z = rng.uniform(-1, 1, (count, robot.n)) * zmax
    return q, qd, z
