"""The friction seam (codegen/friction.py): a model defined here alone, registered in
codegen.friction.MODELS and named in the robot file, goes through the whole pipeline and
runtime.  The test model has no internal state, so a robot mixing it with LuGre has fewer
friction states than joints (nz = 1 for 2 joints): every layout of z (plant, law, tick,
init, runtime) must follow the models' declared state counts, not assume one per joint."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

import ftc_core
from codegen import friction
from codegen.trigpoly import exact
from codegen.pipeline import generate
from codegen.robot_description import RobotFileError, parse_robot
from conftest import PLANAR2_TOML
from ftc_core.design import gains_for_bandwidth, tick_params
from ftc_core.simulate import simulate, simulate_ftc
from ftc_core.trajectory import Sinusoid


class _SmoothCoulombTerms:
    def __init__(self, model, v, name):
        import sympy as sp

        self.rate = ()
        self.force = name(exact(model.fc) * sp.tanh(v / exact(model.v_smooth))
                          + exact(model.viscous) * v, "force")

    def update(self, h):
        return ()

    def implicit_update(self, h):
        return ()


@dataclass(frozen=True)
class SmoothCoulomb(friction.FrictionModel):
    """Stateless: F = fc tanh(v / v_smooth) + viscous v."""
    fc: float
    viscous: float
    v_smooth: float

    kind: ClassVar[str] = "smooth_coulomb"
    states: ClassVar[int] = 0
    parameters: ClassVar[tuple] = (
        friction.Parameter("fc", "N m", 0.0, False, 1e5, "Coulomb level"),
        friction.Parameter("viscous", "N m s/rad", 0.0, False, 1e6, "viscous friction"),
        friction.Parameter("v_smooth", "rad/s", 0.0, True, 10.0, "velocity of the tanh's smoothing"),
    )

    @property
    def breakaway(self) -> float:
        return self.fc

    @property
    def damping(self) -> float:
        return self.viscous + self.fc / self.v_smooth     # the tanh's slope at rest

    def urdf_dynamics(self):
        return self.viscous, self.fc

    def at(self, v, z, name=lambda expr, role: expr, exp=None):     # no e^x to take
        assert z == ()
        return _SmoothCoulombTerms(self, v, name)

    def energy(self, z):
        return 0

    def steady_force(self, v):
        return self.at(v, ()).force


FC, VISCOUS, V_SMOOTH = 0.4, 0.3, 0.02


def _mixed_text() -> str:
    """planar2 with its second joint's LuGre table replaced by the test model's."""
    text = PLANAR2_TOML.read_text().replace('name = "planar2"', 'name = "mixed2"')
    head, second = text.rsplit("[joints.friction]", 1)
    rest = second.split("\n\n", 1)[1] if "\n\n" in second else ""
    return (head + f'[joints.friction]\nmodel = "smooth_coulomb"\nfc = {FC}\nviscous = {VISCOUS}\n'
            f"v_smooth = {V_SMOOTH}\n\n" + rest)


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setitem(friction.MODELS, SmoothCoulomb.kind, SmoothCoulomb)
        desc = parse_robot(_mixed_text(), "mixed2.toml")
        out, _ = generate(desc, tmp_path_factory.mktemp("generated"))
    return ftc_core.load(out)


def test_a_robot_file_names_its_friction_model_and_is_checked_against_its_schema(monkeypatch):
    monkeypatch.setitem(friction.MODELS, SmoothCoulomb.kind, SmoothCoulomb)
    desc = parse_robot(_mixed_text(), "mixed2.toml")
    assert isinstance(desc.joints[0].friction, friction.LuGre)
    assert desc.joints[1].friction == SmoothCoulomb(fc=FC, viscous=VISCOUS, v_smooth=V_SMOOTH)
    with pytest.raises(RobotFileError, match=r"^mixed2.toml: joints\[1\] \(j2\).friction: field 'v_smooth': "
                                             r"must be > 0, got 0.0$"):
        parse_robot(_mixed_text().replace(f"v_smooth = {V_SMOOTH}", "v_smooth = 0.0"), "mixed2.toml")
    with pytest.raises(RobotFileError, match=r"friction: unknown key 'sigma0' \(allowed: model, fc, viscous"):
        parse_robot(_mixed_text().replace(f"v_smooth = {V_SMOOTH}", f"v_smooth = {V_SMOOTH}\nsigma0 = 1.0"),
                    "mixed2.toml")
    monkeypatch.delitem(friction.MODELS, SmoothCoulomb.kind)
    with pytest.raises(RobotFileError, match=r"friction: field 'model': must be one of 'lugre', got 'smooth_coulomb'"):
        parse_robot(_mixed_text(), "mixed2.toml")


def test_layouts_follow_the_models_state_counts(mixed):
    m = mixed.manifest
    assert (m["nq"], m["nz"], m["nx"]) == (2, 1, 5)
    assert [e["size"] for e in m["plant"]["state"]] == [2, 2, 1]
    assert [j["friction"]["model"] for j in m["joints"]] == ["lugre", "smooth_coulomb"]
    law = {e["name"]: e["size"] for e in m["controller"]["state_layout"]}
    tick = {e["name"]: e["size"] for e in m["controller"]["tick"]["state"]}
    assert (law["z_hat"], law["f_hat"], tick["z_other"], tick["z_hat"], tick["q1p"]) == (1, 2, 1, 1, 2)
    assert "#define MIXED2_NZ 1" in (mixed.folder / "mixed2.h").read_text()
    s = mixed.ftc_tick_init(np.array([0.1, -0.2, 0.1, -0.2]), np.array([0.5, -0.5]))
    assert s.shape == (m["controller"]["tick"]["state_size"],) and np.all(np.isfinite(s))


def test_the_generated_friction_is_each_joints_model(mixed):
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd, tau = rng.uniform(-1, 1, 2), rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 2)
        z = rng.uniform(-1e-3, 1e-3, 1)
        zdot, force = mixed.friction(qd, z)
        assert zdot.shape == (1,) and force.shape == (2,)
        assert force[1] == pytest.approx(FC * math.tanh(qd[1] / V_SMOOTH) + VISCOUS * qd[1], rel=1e-14)
        # friction on equals friction off with its torque taken off tau
        np.testing.assert_allclose(mixed.forward_dynamics(q, qd, tau, z),
                                   mixed.forward_dynamics(q, qd, tau - force, z, friction=False), rtol=1e-12)
        # only the LuGre joint stores energy, 1/2 sigma0 z^2
        sigma0 = mixed.manifest["joints"][0]["friction"]["sigma0"]
        assert mixed.energy(q, qd, z)[2] == pytest.approx(sigma0 * z[0] ** 2 / 2, rel=1e-14)
        np.testing.assert_allclose(mixed.steady_friction(qd)[1], force[1], rtol=1e-14)


def test_the_loops_run_a_robot_with_fewer_friction_states_than_joints(mixed):
    ref = [Sinusoid(0.2, 0.5, 0.5, ramp=0.5), Sinusoid(-0.3, 0.4, 0.7, ramp=0.5)]
    params = gains_for_bandwidth(mixed, 60.0, dt=1e-3)        # the scenarios' default bandwidth
    rms = lambda result: np.sqrt(np.mean(result.error ** 2, axis=0))  # noqa: E731
    res = simulate(mixed, ref, 3.0, params)
    assert res.x.shape[1] == 5 and np.all(np.isfinite(res.x))
    assert res.z.shape == (res.t.size, 1) and np.array_equal(res.qd, res.x[:, 2:4])   # x_layout's parts
    # the law compensates each joint's own model: measured 2.9 and 7.3 urad (the same with
    # glibc's AVX2/FMA paths off), against 32 and 252 urad with the compensation off
    assert np.all(rms(res) < 2e-5)
    off = simulate(mixed, ref, 3.0, gains_for_bandwidth(mixed, 60.0, dt=1e-3, friction_comp=False))
    assert rms(off)[1] > 1.5e-4
    ftc = simulate_ftc(mixed, ref, 3.0, tick_params(mixed, params))
    assert np.all(np.isfinite(ftc.tau)) and np.all(np.isfinite(ftc.x))
    assert np.all(rms(ftc) < 1.5e-4)                  # measured 44 and 64 urad
