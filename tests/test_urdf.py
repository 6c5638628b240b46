"""URDF import: what the loader takes from the file, what a robot TOML adds, the one-line
errors, and the whole path `python -m codegen ARM.urdf --tip LINK` -> compiled C."""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ftc_core
from codegen.__main__ import main
from codegen.chain import cos_sin
from codegen.robot_description import RobotFileError, load_robot
from codegen.urdf_description import MIN_COULOMB, PRESLIDING, load_urdf

ROOT = Path(__file__).resolve().parents[1]
WRIST3 = ROOT / "tests" / "robots" / "wrist3.urdf"


def test_limits_friction_and_merged_links_come_from_the_urdf():
    robot = load_urdf(WRIST3, "tool")
    assert robot.name == "wrist3" and robot.joint_names == ("j1", "j2", "j3")   # camera_pan: locked
    j1, j2, j3 = robot.joints
    assert (j1.q_min, j1.q_max, j1.qd_max, j1.tau_max) == (-2.9, 2.9, 2.0, 80.0)
    assert (j3.q_min, j3.q_max) == (-2 * math.pi, 2 * math.pi)                   # continuous
    assert (j1.friction.sigma2, j1.friction.fc, j1.friction.fs) == (0.3, 1.2, 1.2)
    assert j1.friction.sigma0 == pytest.approx(1.2 / PRESLIDING)
    assert j2.friction.fc == MIN_COULOMB and j2.friction.sigma2 == 0.0            # no <dynamics>
    links = [float(j.link.mass) for j in robot.chain.joints]
    assert links == pytest.approx([2.0, 1.5 + 0.3, 0.5])   # camera merged into link2, tool into link3
    # the mount's yaw (1.5707963267949, 4e-14 from pi/2) is exact, so are j2's rpy entries
    assert robot.chain.joints[0].rotation[0][:2] == (0, -1)
    assert all(x in (-1, 0, 1) for row in robot.chain.joints[1].rotation for x in row)


def test_angles_snap_to_quarter_turns_within_1e_9():
    assert cos_sin(math.pi / 2 + 5e-10) == (0, 1)
    assert cos_sin(-math.pi + 1e-10) == (-1, 0)
    c, s = cos_sin(math.pi / 2 + 1e-8)                      # beyond the snap: the true values
    assert (c, s) != (0, 1) and c * c + s * s == 1
    # measured from the float pi/2 (the quarter turn the author meant): 6e-17 from libm's cos
    assert float(c) == pytest.approx(math.cos(math.pi / 2 + 1e-8), rel=1e-8, abs=0)
    c, s = cos_sin(0.3)
    assert (float(c), float(s)) == pytest.approx((math.cos(0.3), math.sin(0.3)), rel=2e-16, abs=0)


def _toml(tmp_path, body: str) -> Path:
    (tmp_path / "wrist3.urdf").write_text(WRIST3.read_text())
    path = tmp_path / "arm.toml"
    path.write_text('[robot]\nname = "arm"\nurdf = "wrist3.urdf"\ntip = "tool"\n' + body)
    return path


def test_a_robot_toml_adds_what_the_urdf_lacks(tmp_path):
    robot = load_robot(_toml(tmp_path, """gravity = [0.0, -9.81, 0.0]
[[joints]]
name = "j2"
armature = 0.02
tau_max = 45.0
[joints.friction]
sigma0 = 900.0
sigma1 = 10.0
sigma2 = 0.4
fc = 0.6
fs = 0.9
vs = 0.05
stribeck_exponent = 2.0
"""))
    j1, j2, _ = robot.joints
    assert robot.name == "arm" and robot.gravity == (0.0, -9.81, 0.0)
    assert (j2.armature, j2.tau_max, j2.qd_max, j2.friction.fs) == (0.02, 45.0, 2.0, 0.9)
    assert j1.armature == 0.0 and j1.tau_max == 80.0                 # untouched: from the URDF


@pytest.mark.parametrize("body, fragment", [
    ('[[joints]]\nname = "camera_pan"\n', "joints[0]: field 'name': must name a chain joint"),
    ('[[joints]]\nname = "j1"\nbacklash = 1.0\n', "joints[0] (j1): unknown key 'backlash'"),
    ('[[joints]]\nname = "j1"\nq_min = 3.0\n', "joints[0] (j1): field 'q_min': must be < q_max"),
    ('[[joints]]\nname = "j1"\narmature = -1.0\n', "joints[0] (j1): field 'armature'"),
    ('colour = "red"\n', "[robot]: unknown key 'colour'"),
])
def test_bad_robot_toml_over_a_urdf(tmp_path, body, fragment):
    path = _toml(tmp_path, body)
    with pytest.raises(RobotFileError) as info:
        load_robot(path)
    assert fragment in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("edit, fragment", [
    (('type="continuous"', 'type="prismatic"'), "joint 'j3': type 'prismatic' is not supported"),
    (('ixx="0.02"', 'ixx="-0.02"'), "link 'link1': inertia must be positive semidefinite"),
    (('<mass value="2.0"/>', '<mass value="-2.0"/>'), "link 'link1': inertial mass must be >= 0"),
    (('<axis xyz="0 -1 0"/>', '<axis xyz="0 0 0"/>'), "joint 'j2': axis xyz must not be zero"),
    (('effort="60"', 'effort="0"'), "field 'tau_max': the URDF gives no <limit effort>"),
    (('xyz="0 0.03 0.3"', 'xyz="0 0.03"'), "joint 'j2' origin xyz: expected 3 finite numbers"),
    (("</robot>", "</robt>"), "not valid XML"),
    (('<axis xyz="0 -1 0"/>', '<axis xyz="0 -1 0"/><mimic joint="j1"/>'),
     "joint 'j2': <mimic joint='j1'> is not supported on the chain"),
    (('name="camera_pan"', 'name="j1"'), "joint 'j1': given twice (joint names must be unique)"),
    (('<link name="flange"/>', '<link name="flange"/><link name="flange"/>'),
     "link 'flange': given twice (link names must be unique)"),
    (('damping="0.3"', 'damping="-0.3"'), "joint 'j1' dynamics damping: must be >= 0, got -0.3"),
    (('friction="1.2"', 'friction="-1.2"'), "joint 'j1' dynamics friction: must be >= 0, got -1.2"),
    (('<mass value="2.0"/>', '<mass/>'), "link 'link1': inertial mass: no value attribute"),
    (('<mass value="2.0"/>', '<mass value="0"/>'),
     "link 'link1': inertia must be 0 for a massless link (inertial mass 0)"),
    (('xyz="0 0.03 0.3"', 'xyz="0 5000 0.3"'),
     "joint 'j2' origin xyz: each coordinate must be within +-10 m (the bound on a robot TOML's lengths)"),
    (('xyz="0.01 0.02 0.15"', 'xyz="0.01 0.02 15"'), "link 'link1' inertial origin xyz: each coordinate must be"),
    (('effort="60"', 'effort="-60"'), "field 'tau_max': the URDF's <limit effort> must be > 0, got -60.0"),
    (('<child link="link3"/>', '<child link="nolink"/>'), "joint 'j3': child link 'nolink' not found"),
])
def test_bad_urdf_is_one_line_naming_the_file_and_element(tmp_path, edit, fragment):
    bad = tmp_path / "bad.urdf"
    bad.write_text(WRIST3.read_text().replace(*edit))
    with pytest.raises(RobotFileError) as info:
        load_urdf(bad, "tool")
    message = str(info.value)
    assert message.startswith(str(bad)) and fragment in message and "\n" not in message


CLOSED = [
    ('<joint name="loop" type="revolute"><parent link="tool"/><child link="link1"/><axis xyz="0 0 1"/>'
     '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>',
     "link 'link1': child of two joints ('j1', 'loop'): a URDF must be a tree (closed chains are not supported)"),
    ('<link name="a"/><link name="b"/><joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
     '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>',
     "links 'b', 'a' form a closed loop: a URDF must be a tree (closed chains are not supported)"),
]


@pytest.mark.parametrize("extra, fragment", CLOSED, ids=["two-parents", "loop"])
def test_a_closed_chain_is_one_line_not_a_hang(tmp_path, extra, fragment):
    """The walk from the tip to the base went round the loop forever."""
    bad = tmp_path / "bad.urdf"
    bad.write_text(WRIST3.read_text().replace("</robot>", extra + "</robot>"))
    proc = subprocess.run([sys.executable, "-m", "codegen", str(bad), "--tip", "tool", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert (proc.returncode, proc.stderr) == (2, f"error: {bad}: {fragment}\n")


def test_robot_names_are_identifiers_casadi_takes(tmp_path, capsys):
    """CasADi refuses '__' in a function name (<name>_mass_matrix): exit 3 before."""
    weird = tmp_path / "weird.urdf"
    weird.write_text(WRIST3.read_text().replace('<robot name="wrist3">', '<robot name="my robot/../x_">'))
    assert load_urdf(weird, "tool").name == "my_robot_x"
    long = tmp_path / "long.urdf"
    long.write_text(WRIST3.read_text().replace('<robot name="wrist3">', f'<robot name="{"w" * 300}">'))
    with pytest.raises(RobotFileError, match=r"long\.urdf: <robot name>: must be at most 32 characters .* got 300; "
                                             r"give --name NAME"):
        load_urdf(long, "tool")
    assert load_urdf(long, "tool", name="w").name == "w"
    assert main([str(WRIST3), "--tip", "tool", "--name", "x__y", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err == ("error: --name: must not contain '__' or end in '_' (CasADi's function "
                                       "names may not hold '__'), got 'x__y'\n")


def test_a_joint_that_moves_no_inertia_is_one_line(tmp_path, capsys):
    """j3 drives link3 (no <inertial>) and the tool: a point mass once massless, M_33 = 0 (exit 3 before:
    'no CasADi translation for ComplexInfinity')."""
    bad = tmp_path / "bad.urdf"
    bad.write_text(WRIST3.read_text().replace('<mass value="0.5"/>', '<mass value="0"/>'))
    assert main([str(bad), "--tip", "tool", "--out", str(tmp_path), "--quiet"]) == 2
    assert capsys.readouterr().err.startswith(f"error: {bad}: joint j3: moves no inertia (no mass off its axis")


def test_cli_errors_exit_2_with_one_line(tmp_path, capsys):
    assert main([str(WRIST3), "--out", str(tmp_path)]) == 2
    assert main([str(WRIST3), "--tip", "nowhere", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].endswith("--tip LINK is needed to pick the chain of a URDF")
    assert "tip link 'nowhere' not found" in err[1]


def test_more_joints_than_the_limit_are_refused_at_once(tmp_path):
    links = "\n".join(f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" '
                      f'izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>' for i in range(41))
    joints = "\n".join(f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/>'
                       f'<origin xyz="0.1 0 0"/><axis xyz="0 0 1"/>'
                       f'<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>' for i in range(40))
    urdf = tmp_path / "snake.urdf"
    urdf.write_text(f'<robot name="snake">{links}{joints}</robot>')
    proc = subprocess.run([sys.executable, "-m", "codegen", str(urdf), "--tip", "l40", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip() == (f"error: {urdf}: 40 joints: this generator handles at most 12 "
                                   "(generation time and C size grow like n^2 to n^3)")


def test_urdf_to_compiled_c(tmp_path):
    """`python -m codegen ARM.urdf --tip LINK` writes C that ftc_core compiles, and its M, C,
    G equal the CasADi graph they were generated from (the URDF arm also meets Pinocchio in
    tests/test_pinocchio.py)."""
    assert main([str(WRIST3), "--tip", "tool", "--out", str(tmp_path)]) == 0
    arm = ftc_core.load(tmp_path / "wrist3")
    assert arm.n == 3 and arm.manifest["joints"][2]["name"] == "j3"
    q, qd = np.array([0.3, -0.7, 1.1]), np.array([0.5, -0.2, 0.9])
    m = arm.mass_matrix(q)
    np.testing.assert_allclose(m, m.T, rtol=0, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    tau = arm.mass_matrix(q) @ np.ones(3) + arm.coriolis_matrix(q, qd) @ qd + arm.gravity(q)
    np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau, np.zeros(3), friction=False), np.ones(3),
                               rtol=1e-12)


@pytest.fixture(scope="module")
def panda(tmp_path_factory) -> Path:
    """`python -m codegen panda.urdf --tip panda_link8` (example-robot-data's Franka Panda),
    generated once for this module: its folder."""
    from importlib.metadata import distribution

    urdf = Path(distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf"))
    out = tmp_path_factory.mktemp("panda")
    assert main([str(urdf), "--tip", "panda_link8", "--out", str(out)]) == 0
    return out / "panda"


def test_the_panda_generates_within_400_kib_of_c(panda):
    """Issue 13's size target for a 7-DoF arm: at most 400 KiB of C and headers (measured
    392.9 KiB; the generated text is the same on every machine for one CasADi and SymPy).
    bench/panda.py measures its time, compile and instruction counts."""
    files = sorted(panda.glob("*.[ch]"))
    assert len(files) > 10
    assert sum(f.stat().st_size for f in files) / 1024 <= 400


def test_the_pandas_light_coupled_mode_gets_the_gains_on_m_q_and_the_tick_holds_it(panda):
    """Joints 1 and 3 of the Panda are near collinear while joint 2 is near 0: a coupled mode
    of about 0.03 kg m^2, against J of 1.6 and 0.8 kg m^2.  Constant gains (Kd = J K2) leave
    the sampled-data loop with the full M(q) unstable at 107 of 256 configurations
    (design.coupled_spectral_radius), and the fault-free tick, held at such a pose with the
    campaign's encoders, chatters joints 1 and 3 at the torque limit: 87 and 75 N m RMS from
    the 20 ms moving average (measured, noise seeds 0-3).  gains_for_bandwidth moves the part of
    K2 and gamma_f / J that every joint shares onto M(q): stable at every sample (largest
    radius 0.959), chatter 1.9-2.1 N m at most (joint 2) and 0.06 mrad RMS tracking."""
    from ftc_core.design import coupled_spectral_radius, gains_for_bandwidth, tick_params
    from ftc_core.simulate import simulate_ftc
    from ftc_core.trajectory import Sinusoid

    robot = ftc_core.load(panda)
    constant = gains_for_bandwidth(robot, 60.0)                 # no dt: no check, constant gains
    assert constant.kd_mass == 0 and constant.gamma_mass == 0
    assert (coupled_spectral_radius(robot, constant, 1e-3) >= 1).sum() >= 80
    with pytest.raises(ValueError, match="of 256 configurations"):
        gains_for_bandwidth(robot, 60.0, dt=1e-3, mass_scheduling=False)
    gains = gains_for_bandwidth(robot, 60.0, dt=1e-3)
    assert gains.kd_mass > 0 and gains.gamma_mass > 0
    assert coupled_spectral_radius(robot, gains, 1e-3).max() < 0.97

    hold = [Sinusoid(q, 0.0, 0.2) for q in (0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8)]
    count, window = np.radians(1 / 48), 20

    def chatter(params, seed):
        res = simulate_ftc(robot, hold, 2.0, tick_params(robot, params, q_quantum=count, noise_std=1e-4),
                           q_quantum=count, noise_std=1e-4, seed=seed)
        tau = np.asarray(res.tau)[1000:]
        mean = np.array([np.convolve(t, np.ones(window) / window, "same") for t in tau.T]).T
        return np.sqrt(((tau - mean)[window:-window] ** 2).mean(0)), res.rms_error(1.0, 2.0)

    for seed in (0, 1):
        held, error = chatter(gains, seed)
        assert held.max() <= 2.5 and error.max() <= 1.5e-4
        assert chatter(constant, seed)[0][[0, 2]].min() >= 50


def test_an_arm_too_light_for_the_constant_design_gets_every_gain_on_m_q(tmp_path):
    """The SO-100 of example-robot-data (to its jaw): its lightest joint has J of 9.2e-5 kg m^2,
    so lam = 1 N m/rad gives lam / J = 10,867, beyond the 9,600 at which three poles at
    -60 rad/s can be placed.  Constant gains fail with that reason in one line; the default
    design takes Lambda per unit inertia and puts K2 and gamma_f / J wholly on M(q), stable at
    every sampled configuration (largest radius measured 0.979)."""
    from importlib.metadata import distribution

    from ftc_core.design import coupled_spectral_radius, gains_for_bandwidth

    urdf = Path(distribution("example-robot-data").locate_file(
        "cmeel.prefix/share/example-robot-data/robots/so_arm_description/urdf/so100.urdf"))
    assert main([str(urdf), "--tip", "jaw", "--out", str(tmp_path)]) == 0
    robot = ftc_core.load(next(tmp_path.iterdir()))
    with pytest.raises(ValueError, match="lam/J = 10867.3 is too large"):
        gains_for_bandwidth(robot, 60.0, dt=1e-3, mass_scheduling=False)
    gains = gains_for_bandwidth(robot, 60.0, dt=1e-3)
    assert np.all(gains.k2 == 0) and gains.kd_mass > 0 and gains.gamma_mass > 0
    assert np.all(gains.gamma_f <= 1e-12 * gains.gamma_mass * gains.inertia)       # 0 but for rounding
    np.testing.assert_allclose(gains.lam / gains.inertia, (gains.lam / gains.inertia)[0], rtol=1e-12)
    assert coupled_spectral_radius(robot, gains, 1e-3).max() < 0.99


UR5_SCENARIOS = sorted((ROOT / "scenarios" / "ur5").glob("*.toml"))


def test_the_ur5_has_a_fault_free_an_actuator_fault_and_a_sensor_fault_scenario():
    from ftc_core.scenario import load

    kinds = []
    for path in UR5_SCENARIOS:
        scenario = load(path)
        assert scenario.robot == "ur5" and scenario.claims
        kinds.append(tuple(sorted({"sensor" if f.is_sensor else "actuator" for f in scenario.faults})))
    assert sorted(kinds) == [(), ("actuator",), ("sensor",)]


@pytest.mark.parametrize("path", UR5_SCENARIOS, ids=[p.stem for p in UR5_SCENARIOS])
def test_ur5_scenario_claims_hold(path, tmp_path):
    """The whole tool on an arm imported from its URDF (codegen/robots/ur5.toml ->
    generated/ur5): every claim of each UR5 scenario holds (`ftc run --check`)."""
    from ftc_core.cli import main as ftc

    assert ftc(["run", str(path), "--out", str(tmp_path), "--check", "--quiet"]) == 0


def test_ur5_campaign_runs(tmp_path):
    """`ftc campaign campaigns/ur5.toml` runs on the imported arm (a few runs: the figures are
    in what it prints and its summary.json)."""
    import json

    from ftc_core.cli import main as ftc

    assert ftc(["campaign", str(ROOT / "campaigns" / "ur5.toml"), "--runs", "3", "--workers", "1",
                "--out", str(tmp_path), "--quiet"]) == 0
    assert json.loads((tmp_path / "summary.json").read_text())["runs"] == 3


def test_a_ur5_wrist_stuck_at_rest_is_isolated_and_not_run_away():
    """Run 139 of `ftc campaign campaigns/ur5.toml`: the wrist 3 primary sticks while its
    reference holds, just before a waypoint move.  The joint creeps off the stuck reading and,
    when the move starts, runs away from it; the stuck observer's injection grows past thr_model
    only once the encoders are 0.25 rad apart.  The model test blames the active encoder at any
    disagreement (its observer is modelled at the feedback, exactly), so the stuck primary is
    latched: over 8 noise seeds 0.393-0.395 s after the onset, the joint at most 0.30 rad off,
    and the same with the other observer's test confined to |D| < 0.25 rad (the wrist 3's
    linear_range spans its readings: its angle barely moves the model).  When the model test
    stopped at 0.25 rad for both encoders, 4 of the 8 ran away (thousands of rad) and the
    healthy backup was latched failed once its reading left the range."""
    from ftc_core.campaign import draw, spec
    from ftc_core.design import LINEAR_RANGE, gains_for_bandwidth, tick_params
    from ftc_core.sensor_faults import SensorFault
    from ftc_core.simulate import simulate_ftc

    campaign = spec.load(ROOT / "campaigns" / "ur5.toml")
    run = draw.draw(campaign, 1, 139)
    assert (run.fault_class, run.joint, run.encoder, run.motion) == ("sensor_stuck", 5, "primary", "waypoints")
    arm = ftc_core.load("ur5")
    params = tick_params(arm, gains_for_bandwidth(arm, 60.0, dt=1e-3), q_quantum=campaign.q_quantum,
                         noise_std=campaign.noise_std)
    confined = params.with_(linear_range=np.full(arm.n, LINEAR_RANGE))
    sense = dict(sensor_faults=[SensorFault(5, "primary", "stuck", run.onset)], q_quantum=campaign.q_quantum,
                 noise_std=campaign.noise_std)
    for seed in range(8):
        res = simulate_ftc(arm, run.references, 10.0, params, seed=seed, **sense)
        assert res.isolation_time(5, "primary") <= run.onset + 0.45               # measured +0.39 s
        assert res.isolation_time(5, "backup") == np.inf
        assert np.abs(res.error[:, 5]).max() <= 0.33     # measured 0.087-0.303 rad over the seeds (0.299 before
                                                         # the law's implicit friction step)
        if seed < 2:
            narrow = simulate_ftc(arm, run.references, 10.0, confined, seed=seed, **sense)
            assert narrow.isolation_time(5, "primary") == res.isolation_time(5, "primary")
