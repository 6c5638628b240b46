"""Gain design and linear analysis of the backstepping loop (python-control).

Per joint, with the exact model cancelled, the error dynamics decouple into
    e1' = -k1 e1 + e2,   J e2' = -lam e1 - J k2 e2 + f - f_hat,   f_hat' = gamma_f e2
whose characteristic polynomial is
    J s^3 + J (k1 + k2) s^2 + (J k1 k2 + gamma_f + lam) s + gamma_f k1       (adaptation on)
    s^2 + (k1 + k2) s + k1 k2 + lam / J                                      (adaptation off).
gains_for_bandwidth places the adaptive loop's three poles at -omega: k2 = 3 omega - k1,
gamma_f = J omega^3 / k1, and (k1 - omega)^3 = lam k1 / J.  The linearisation itself is the full
coupled model at a reference point, built from the generated mass and Coriolis matrices
(linearize), so python-control sees the coupling, not this idealisation.

The decoupled design holds only where M(q) = diag(J).  Elsewhere constant gains (Kd = J K2,
gamma_f) act on the true M(q), and on a configuration much lighter than J, or a light coupled
mode, they are too fast for the servo period.  coupled_spectral_radius samples the
sampled-data loop with the full M(q) over the workspace.  gains_for_bandwidth keeps the gains
constant where that loop is stable at every sample (the ED-7220C, the UR5); otherwise it moves
onto M(q) (kd_mass, gamma_mass: codegen/control_laws.py) the part of K2 and gamma_f / J common
to all joints (the Panda), or all of it (the Kinova, the Z1, the SO-100).  Where M(q) = diag(J)
each is the same design.
"""
from __future__ import annotations

import math
import weakref

import numpy as np

from .controller import ControllerParams


def _primes(count: int) -> list[int]:
    out, k = [], 2
    while len(out) < count:
        if all(k % p for p in out):
            out.append(k)
        k += 1
    return out


def configurations(robot, samples: int = 256) -> np.ndarray:
    """(samples, n) joint configurations spread over the limits: the Halton sequence (bases
    the first n primes, first point skipped).  Plain arithmetic, so the design is the same on
    every machine and numpy version (no random generator)."""
    points = np.empty((samples, robot.n))
    for j, base in enumerate(_primes(robot.n)):
        for k in range(samples):
            index, f, x = k + 1, 1.0, 0.0
            while index:
                f /= base
                x += f * (index % base)
                index //= base
            points[k, j] = x
    return robot.limits.q_min + points * (robot.limits.q_max - robot.limits.q_min)


def joint_inertias(robot, samples: int = 256) -> np.ndarray:
    """Mean diagonal of M(q) over configurations inside the limits: the J that scales K2."""
    return np.diagonal(robot.mass_matrix(configurations(robot, samples)), axis1=1, axis2=2).mean(axis=0)


def adaptive_poles(k1, k2, inertia, lam, gamma_f) -> np.ndarray:
    """Per joint, the three poles of the decoupled adaptive error system, (n, 3)."""
    return np.array([np.roots([j, j * (a + b), j * a * b + g + l, g * a])
                     for a, b, j, l, g in zip(k1, k2, inertia, lam, gamma_f)])


def nominal_poles(k1, k2, inertia, lam) -> np.ndarray:
    """Per joint, the two poles without adaptation, (n, 2)."""
    return np.array([np.roots([1.0, a + b, a * b + l / j]) for a, b, j, l in zip(k1, k2, inertia, lam)])


def _k1_for_triple_pole(omega: float, ratio: float) -> float:
    """Root of (k1 - omega)^3 = ratio k1 in (omega, 3 omega), ratio = lam / J."""
    roots = np.roots([1.0, -3 * omega, 3 * omega**2 - ratio, -omega**3])
    real = roots[np.abs(roots.imag) < 1e-9].real
    ok = real[(real > omega - 1e-12) & (real < 3 * omega)]
    if ok.size == 0:
        raise ValueError(f"no gains place the poles at -{omega}: lam/J = {ratio:.6g} is too large "
                         f"(at most 8 omega^2 / 3 = {8 * omega**2 / 3:.6g}; pass a smaller lam)")
    return float(ok.min())


def gains_for_bandwidth(robot, omega, dt: float | None = None, lam=1.0, inertia=None,
                        f_max_fraction: float = 0.8, mass_scheduling: bool | None = None,
                        **flags) -> ControllerParams:
    """Gains placing each joint's adaptive error poles at -omega.

    Parameters
    ----------
    robot : Robot
        The loaded robot (its mass matrix gives J when `inertia` is None).
    omega : float or array_like
        The bandwidth, rad/s, for every joint or per joint.
    dt : float, optional
        The servo period, s: the design is then checked against it (every pole of the ZOH
        discretisation of the decoupled loop inside |z| < 1, else ValueError).
    lam : float or array_like
        Lambda, the weight of e1 in V, N m/rad.
    inertia : array_like, optional
        J per joint, kg m^2 (default: the mean diagonal of M over the joint ranges).
    f_max_fraction : float
        The projection bound of f_hat as a fraction of tau_max.
    mass_scheduling : bool, optional
        False: constant gains.  True: K2 and gamma_f / J wholly on M(q) (kd_mass, gamma_mass),
        with Lambda per unit inertia (lam_i = J_i min(lam / J)) so that every joint has the same
        K2 and gamma_f / J.  None (default): with dt given, the first of the constant gains,
        their shared part on M(q) (schedule) and the whole on M(q) whose sampled-data loop with
        the full M(q) is stable at every configuration sampled (coupled_spectral_radius); without
        dt, constant.  With dt, the gains returned are stable there, else ValueError.
    **flags
        friction_comp, adapt_f, adapt_rho.

    Returns
    -------
    ControllerParams
        The gains, with gamma_rho = 0 and rho_max = 0.9.
    """
    n = robot.n
    omega = np.broadcast_to(np.asarray(omega, dtype=float), (n,))
    lam = np.broadcast_to(np.asarray(lam, dtype=float), (n,))
    inertia = joint_inertias(robot) if inertia is None else np.broadcast_to(np.asarray(inertia, float), (n,))
    def candidates():                    # constant, then partly, then wholly on M(q), made when asked
        if mass_scheduling is not True:
            try:
                constant = _placed(robot, omega, lam, inertia, f_max_fraction, dt, flags)
            except ValueError:
                if mass_scheduling is False:
                    raise                # else lam / J is too large for a light joint: on M(q)
            else:
                yield constant
                if mass_scheduling is False:
                    return
                yield schedule(constant)
        # Lambda per unit inertia, so that every joint gets the same K1, K2 and gamma_f / J
        # (omega alike), all of which then go on M(q)
        yield schedule(_placed(robot, omega, inertia * np.min(lam / inertia), inertia, f_max_fraction, dt, flags))

    if dt is None:
        return next(candidates())
    for params in candidates():
        coupled = coupled_spectral_radius(robot, params, dt)
        if coupled.max() < 1.0:
            return params
    raise ValueError(f"bandwidth {omega} rad/s is not stable at dt = {dt} s on {robot.name} at "
                     f"{int((coupled >= 1.0).sum())} of {coupled.size} configurations (coupled pole radius "
                     f"up to {coupled.max():.3g}; mass_scheduling={mass_scheduling})")


def _placed(robot, omega, lam, inertia, f_max_fraction, dt, flags) -> ControllerParams:
    """The constant gains of gains_for_bandwidth, checked on the decoupled sampled-data loop."""
    k1 = np.array([_k1_for_triple_pole(w, l / j) for w, l, j in zip(omega, lam, inertia)])
    params = ControllerParams(
        k1=k1, k2=3 * omega - k1, inertia=inertia.copy(), lam=np.array(lam, dtype=float),
        gamma_f=inertia * omega**3 / k1, leak_f=np.zeros(robot.n), f_max=f_max_fraction * robot.limits.tau_max,
        gamma_rho=np.zeros(robot.n), rho_max=np.full(robot.n, 0.9), tau_max=robot.limits.tau_max.copy(), **flags)
    if dt is not None:
        radius = discrete_spectral_radius(params, dt)
        if np.any(radius >= 1.0):
            raise ValueError(f"bandwidth {omega} rad/s is not stable at dt = {dt} s "
                             f"(discrete pole radius {radius})")
    return params


def schedule(params: ControllerParams) -> ControllerParams:
    """The same gains with the part of K2 and of gamma_f / J that every joint shares on M(q):
    kd_mass = min K2, gamma_mass = min gamma_f / J, the rest per joint at J.  Where M(q) =
    diag(J) the law is unchanged; elsewhere every coupled mode gets at least that part of the
    designed poles."""
    kd_mass = float(np.min(params.k2))
    gamma_mass = float(np.min(params.gamma_f / params.inertia))
    # the shared parts leave 0 at the joint that set them; clipped, since a - min(a) can round below 0
    return params.with_(k2=np.maximum(params.k2 - kd_mass, 0.0), kd_mass=kd_mass,
                        gamma_f=np.maximum(params.gamma_f - gamma_mass * params.inertia, 0.0), gamma_mass=gamma_mass)


def design_k2(params: ControllerParams) -> np.ndarray:
    """Per joint, K2 where M(q) = diag(J): k2 + kd_mass."""
    return params.k2 + params.kd_mass


def design_gamma(params: ControllerParams) -> np.ndarray:
    """Per joint, gamma_f where M(q) = diag(J): gamma_f + gamma_mass J."""
    return params.gamma_f + params.gamma_mass * params.inertia


def decoupled_ss(params: ControllerParams, joint: int):
    """The decoupled adaptive error system of one joint as control.ss: input f, output e1."""
    import control

    k1, k2, j = params.k1[joint], design_k2(params)[joint], params.inertia[joint]
    lam, g = params.lam[joint], design_gamma(params)[joint] * params.adapt_f
    a = np.array([[-k1, 1.0, 0.0], [-lam / j, -k2, -1.0 / j], [0.0, g, 0.0]])
    b = np.array([[0.0], [1.0 / j], [0.0]])
    return control.ss(a, b, np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 1)))


def sampled_data_loop(params: ControllerParams, joint: int, dt: float):
    """The decoupled loop as the servo runs it, as a discrete control.ss: the joint (a double
    integrator J e1'' = u + f after model cancellation) under a ZOH torque computed from
    the sampled state, and f_hat integrated by forward Euler.  State [e1, e1', f_hat]."""
    import control

    k1, k2, j = params.k1[joint], design_k2(params)[joint], params.inertia[joint]
    lam, g = params.lam[joint], design_gamma(params)[joint] * params.adapt_f
    plant = control.c2d(control.ss([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0 / j]], np.eye(2),
                                   np.zeros((2, 1))), dt)
    phi, gam = np.asarray(plant.A), np.asarray(plant.B)
    # u = -lam e1 - J k2 (e1' + k1 e1) - J k1 e1' - f_hat ;  e2 = e1' + k1 e1
    gain = np.array([-lam - j * k2 * k1, -j * (k1 + k2)])
    a = np.zeros((3, 3))
    a[:2, :2] = phi + gam @ gain[None, :]
    a[:2, 2] = -gam[:, 0]
    a[2, :] = [dt * g * k1, dt * g, 1.0]
    b = np.vstack([gam, [[0.0]]])
    return control.ss(a, b, np.array([[1.0, 0.0, 0.0]]), np.zeros((1, 1)), dt)


def discrete_spectral_radius(params: ControllerParams, dt: float) -> np.ndarray:
    """Per joint, max |z| of the sampled-data loop at period dt (< 1: stable)."""
    import control

    return np.array([np.max(np.abs(control.poles(sampled_data_loop(params, i, dt))))
                     for i in range(params.k1.size)])


def damping_gain(params: ControllerParams, mass: np.ndarray) -> np.ndarray:
    """Kd at a configuration whose mass matrix is `mass`: J K2 + kd_mass M."""
    return np.diag(params.inertia * params.k2) + params.kd_mass * mass


def adaptation_gain(params: ControllerParams, mass: np.ndarray) -> np.ndarray:
    """Gamma_f at a configuration whose mass matrix is `mass`: gamma_f + gamma_mass M."""
    return np.diag(params.gamma_f) + params.gamma_mass * mass


def coupled_sampled_loop(params: ControllerParams, mass: np.ndarray, dt: float) -> np.ndarray:
    """sampled_data_loop for all joints at once, with the full mass matrix of one
    configuration: M e1'' = u + f under a ZOH torque u = -lam e1 - Kd e2 - M K1 e1' - f_hat
    from the sampled state, f_hat by forward Euler.  The discrete state matrix over
    [e1, e1', f_hat] (3n x 3n)."""
    n = mass.shape[0]
    inv, eye, zero = np.linalg.inv(mass), np.eye(n), np.zeros((n, n))
    k1, kd = np.diag(params.k1), damping_gain(params, mass)
    gain = np.hstack([-np.diag(params.lam) - kd @ k1, -kd - mass @ k1])
    phi, gam = np.block([[eye, dt * eye], [zero, eye]]), np.vstack([dt**2 / 2 * inv, dt * inv])
    adapt = float(params.adapt_f) * adaptation_gain(params, mass)
    return np.block([[phi + gam @ gain, -gam], [dt * adapt @ np.hstack([k1, eye]), eye]])


def coupled_spectral_radius(robot, params: ControllerParams, dt: float, samples: int = 256) -> np.ndarray:
    """Per configuration of `configurations(robot, samples)`, max |z| of coupled_sampled_loop
    (< 1: stable there)."""
    loops = np.array([coupled_sampled_loop(params, m, dt) for m in robot.mass_matrix(configurations(robot, samples))])
    return np.abs(np.linalg.eigvals(loops)).max(axis=1)


def linearize(robot, params: ControllerParams, ref_point, dt: float | None = None):
    """The coupled closed-loop error system at a reference point [q_d, qd_d, qdd_d] as
    control.ss: state [e1, e2, f_hat], input the additive fault torque, output e1.
    With dt, returns (continuous, its ZOH sampling at dt): the coupled continuous loop seen
    at the servo instants.  The sampled-data effect of computing the torque once per
    period is what sampled_data_loop / discrete_spectral_radius capture, per joint.

    The exact, frictionless model under the law gives M e2' = -C(q, v) e2 - lam e1 - Kd e2
    - f_hat + f (Kd: damping_gain), whose right-hand side vanishes at xi = 0, f = 0, so the
    derivatives of M^-1 and C drop out there: with M, C at (q_d, qd_d),
        A = [[-K1, 1, 0], [-M^-1 lam, -M^-1 (C + Kd), -M^-1], [0, a_f Gamma_f, -a_f leak_f]],
        B = [0; M^-1; 0]
    (tests hold A and B to finite differences of the generated <robot>_error_dynamics)."""
    import control

    n = robot.n
    ref = np.asarray(ref_point, dtype=float)
    q_d, qd_d = ref[:n], ref[n:2 * n]
    mass = robot.mass_matrix(q_d)
    inv = np.linalg.inv(mass)
    damping = robot.coriolis_matrix(q_d, qd_d) + damping_gain(params, mass)
    adapt = float(params.adapt_f)
    z, eye = np.zeros((n, n)), np.eye(n)
    a = np.block([[-np.diag(params.k1), eye, z],
                  [-inv * params.lam, -inv @ damping, -inv],
                  [z, adapt * adaptation_gain(params, mass), -adapt * np.diag(params.leak_f)]])
    b = np.vstack([z, inv, z])
    c = np.hstack([eye, np.zeros((n, 2 * n))])
    sys = control.ss(a, b, c, np.zeros((n, n)))
    return sys if dt is None else (sys, control.c2d(sys, dt))


_PLANT_RATES = weakref.WeakKeyDictionary()      # robot -> the largest friction damping rate, 1/s


class StaleModel(ValueError):
    """A generated model whose manifest lacks what this runtime reads: the robot, not the period."""


def plant_period_limit(robot) -> float:
    """The longest servo period, s, at which the plant step (docs/dynamics.md) stays stable with
    the joints' friction: its explicit-midpoint rigid-body step holds a damping rate r only
    while r dt <= 2, and r is the largest eigenvalue of M(q)^-1 diag(damping) over
    `configurations` (each joint's friction model's `damping`, the manifest's).  inf without
    damping.  A light joint with real viscous friction is the case: the Z1 of
    example-robot-data's gripper, 1 N m s/rad on 3.2e-4 kg m^2, limits it to 0.56 ms."""
    if robot not in _PLANT_RATES:
        joints = robot.manifest["joints"]
        if any("damping" not in j["friction"] for j in joints):
            raise StaleModel(f"{robot.folder}: its manifest gives no friction damping per joint (a model "
                             "of another codegen: regenerate it)")
        damping = np.array([j["friction"]["damping"] for j in joints])
        masses = robot.mass_matrix(configurations(robot))
        rates = np.linalg.eigvals(np.linalg.solve(masses, np.broadcast_to(np.diag(damping), masses.shape)))
        _PLANT_RATES[robot] = float(np.max(rates.real, initial=0.0))
    rate = _PLANT_RATES[robot]
    return 2.0 / rate if rate > 0 else math.inf


def check_plant_period(robot, dt: float) -> None:
    """ValueError, in one line, when the plant step is unstable at dt (plant_period_limit)."""
    limit = plant_period_limit(robot)
    if dt > limit:
        damping = [j["friction"]["damping"] for j in robot.manifest["joints"]]
        inertia = np.diagonal(robot.mass_matrix(configurations(robot)), axis1=1, axis2=2).min(axis=0)
        worst = int(np.argmax(np.array(damping) / inertia))
        raise ValueError(f"the plant step is unstable at dt = {dt:g} s on {robot.name}: joint "
                         f"'{robot.joint_names[worst]}' has {damping[worst]:g} N m s/rad of friction damping "
                         f"on as little as {inertia[worst]:.3g} kg m^2; simulate at dt <= {limit:.3g} s")


def breakaway(robot) -> np.ndarray:
    """Per joint, N m: the largest torque its friction holds at rest (LuGre: Fs), from the
    manifest's friction model."""
    return np.array([j["friction"]["breakaway"] for j in robot.manifest["joints"]])


def unknown_input_bound(robot, disturbance=None, samples: int = 256) -> np.ndarray:
    """f+ per joint, rad/s^2: the largest acceleration a torque disturbance d (per joint,
    default 2 Fs + 10 % tau_max, Fs the breakaway torque: friction-model error plus small
    unmodelled torques) can
    cause, max over configurations of sum_j |M^-1_ij| d_j."""
    fs = breakaway(robot)
    d = 2 * fs + 0.1 * robot.limits.tau_max if disturbance is None else np.asarray(disturbance, float)
    inv = np.linalg.inv(robot.mass_matrix(configurations(robot, samples)))
    return np.max(np.abs(inv) @ d, axis=0)


def own_friction_error(robot, samples: int = 256) -> np.ndarray:
    """Per joint, rad/s^2: the largest acceleration FRICTION_UNCERTAINTY x Fs of the joint's own
    friction causes on it, max over configurations of M^-1_jj.  The other joints' friction
    errors reach both of its observers alike and cancel in their comparison; its own differs
    between two observers at different velocities."""
    fs = breakaway(robot)
    inv = np.linalg.inv(robot.mass_matrix(configurations(robot, samples)))
    return FRICTION_UNCERTAINTY * fs * np.max(np.diagonal(inv, axis1=1, axis2=2), axis=0)


def shift_errors(robot, joint: int, offsets, samples: int = 64) -> np.ndarray:
    """rad/s^2, per offset: a bound on the error of the non-feeding observer's model when its
    angle of `joint` is that far from the feedback's (codegen/ftc_tick.py shifts the model from
    the feedback to first order in gravity, with the feedback's M), max over configurations: the
    gravity remainder G(q + offset) - G(q) - dG/dq offset through M^-1, plus the change of
    M^-1's row times the torque it acts on, bounded by tau_max + |G|."""
    qs = configurations(robot, samples)
    inv = np.linalg.inv(robot.mass_matrix(qs))
    gravity = robot.gravity(qs)
    step = 1e-5
    up, down = qs.copy(), qs.copy()
    up[:, joint] += step
    down[:, joint] -= step
    slope = (robot.gravity(up) - robot.gravity(down)) / (2 * step)
    torque = robot.limits.tau_max + np.abs(gravity)
    out = []
    for offset in offsets:
        shifted = qs.copy()
        shifted[:, joint] += offset
        remainder = np.abs(np.einsum("kj,kj->k", inv[:, joint, :], robot.gravity(shifted) - gravity - slope * offset))
        row_change = np.abs(np.linalg.inv(robot.mass_matrix(shifted))[:, joint, :] - inv[:, joint, :])
        out.append(np.max(remainder + np.einsum("kj,kj->k", row_change, torque)))
    return np.array(out)


def worst_shift_error(robot, joint: int, points: int = 16) -> float:
    """rad/s^2: the largest shift_errors over the joint's travel (`points` offsets up to it)."""
    travel = robot.limits.q_max[joint] - robot.limits.q_min[joint]
    return float(shift_errors(robot, joint, np.linspace(0, travel, points)[1:]).max())


_LINEAR_RANGES = weakref.WeakKeyDictionary()   # robot -> {thr_model: linear ranges}


def linear_ranges(robot, thr_model) -> np.ndarray:
    """The tick's linear_range per joint, rad: LINEAR_RANGE, or the whole span of readings
    (the travel plus RANGE_MARGIN each side) where worst_shift_error stays within
    SHIFT_ERROR_FRACTION x thr_model.  That holds on a joint whose angle enters neither M nor G
    (a vertical waist, a wrist roll about a symmetric tool), where a stuck or drifting inactive
    encoder is otherwise never blamed by the model once |D| passes LINEAR_RANGE however large
    its observer's injection grows (the active encoder is blamed at any |D|: its observer is
    modelled at the feedback)."""
    key = tuple(np.asarray(thr_model, dtype=float))
    known = _LINEAR_RANGES.setdefault(robot, {})
    if key not in known:           # once per robot, not per scenario variant or panel Run
        travel = robot.limits.q_max - robot.limits.q_min
        known[key] = np.array([travel[j] + 2 * RANGE_MARGIN
                               if worst_shift_error(robot, j) <= SHIFT_ERROR_FRACTION * thr_model[j]
                               else LINEAR_RANGE for j in range(robot.n)])
    return known[key].copy()


def velocity_errors(robot, joint: int, deltas, samples: int = 64) -> np.ndarray:
    """rad/s^2, per velocity difference delta: a bound on the error of the non-feeding
    observer's model when its velocity of `joint` is delta from the feedback's
    (codegen/ftc_tick.py takes the Coriolis and centrifugal torque b(v) = C(q, v) v at the
    feedback's velocity), max over configurations and over velocities within qd_max.  b is
    quadratic in v, so b(v + delta e_j) - b(v) = 2 delta Gamma_j v + delta^2 Gamma_jj, and
    through row j of M^-1 its size is at most |a_jj| delta^2 + 2 |delta| sum_l |a_jl| qd_max_l,
    a_jl = (M^-1 Gamma_jl)_j."""
    qs = configurations(robot, samples)
    row = np.linalg.inv(robot.mass_matrix(qs))[:, joint, :]
    unit = np.eye(robot.n)
    coriolis = lambda v: np.einsum("kil,l->ki", robot.coriolis_matrix(qs, np.broadcast_to(v, qs.shape)), v)
    own = coriolis(unit[joint])
    # Gamma_jl = (b(e_j + e_l) - b(e_j) - b(e_l)) / 2 for l != j, and Gamma_jj = b(e_j)
    gammas = [own if l == joint else (coriolis(unit[joint] + unit[l]) - own - coriolis(unit[l])) / 2
              for l in range(robot.n)]
    a = np.abs(np.stack([np.einsum("ki,ki->k", row, gamma) for gamma in gammas], axis=1))
    linear = 2 * a @ robot.limits.qd_max
    deltas = np.abs(np.asarray(deltas, dtype=float))
    return np.max(a[:, joint, None] * deltas**2 + linear[:, None] * deltas, axis=0)


_VELOCITY_RANGES = weakref.WeakKeyDictionary()   # robot -> {thr_model: velocity ranges}


def velocity_ranges(robot, thr_model) -> np.ndarray:
    """The tick's velocity_range per joint, rad/s: the largest difference between the two
    observers' velocities at which velocity_errors stays within SHIFT_ERROR_FRACTION x
    thr_model (at most MAX_VELOCITY_RANGE).  Beyond it the model test does not blame: a joint
    running away past a stuck reading at 28 rad/s made the healthy observer's model, taken at
    the stuck one's velocity, inject more than thr_model (docs/sensor_ftc.md)."""
    key = tuple(np.asarray(thr_model, dtype=float))
    known = _VELOCITY_RANGES.setdefault(robot, {})
    if key not in known:
        grid = np.geomspace(1e-3, MAX_VELOCITY_RANGE, 2001)
        ranges = []
        for j in range(robot.n):
            within = velocity_errors(robot, j, grid) <= SHIFT_ERROR_FRACTION * thr_model[j]
            # the error grows with |delta|: the range ends at the first point beyond the budget
            ranges.append(MAX_VELOCITY_RANGE if within.all() else (grid[np.argmin(within) - 1] if within[0] else 0.0))
        known[key] = np.array(ranges)
    return known[key].copy()


def observer_gains(robot, f_plus=None) -> tuple[np.ndarray, np.ndarray]:
    """Super-twisting gains lambda = 1.5 sqrt(f+), alpha = 1.1 f+ (Levant's rule, proven to
    converge by Seeber & Horn 2017)."""
    f_plus = unknown_input_bound(robot) if f_plus is None else np.asarray(f_plus, float)
    return 1.5 * np.sqrt(f_plus), 1.1 * f_plus


# Blame thresholds as fractions of f+ (unknown_input_bound: the acceleration 2 Fs + 10 % tau_max
# can cause).  Fault-free, over random motions with the plant's masses and inertias +-20 % and
# friction +-50 % from the model, the observers' |d| peaked at 0.09-0.17 f+ per joint and
# |d - baseline| at 0.04-0.07 f+ (docs/sensor_ftc.md says how it was measured).
INJECTION_FRACTION = 0.08    # |d - baseline| gap
MODEL_FRACTION = 0.3         # |d| gap
# ... and never below the acceleration a friction error of FRICTION_UNCERTAINTY x Fs causes: two
# observers at different velocities see different friction errors, which do not cancel (on a
# light joint, the ED-7220C's wrists, friction error is most of the model error: 0.5 Fs / M is
# 21 rad/s^2 on the wrist roll, above 8 % of f+).
FRICTION_UNCERTAINTY = 0.5
LINEAR_RANGE = 0.25          # rad: |D| up to which the model test may blame the inactive encoder ...
# ... on a joint whose angle moves the model; where the first-order shift stays within this
# fraction of thr_model over the joint's whole travel, the test may blame at any |D|; the same
# fraction bounds the error of taking the Coriolis terms at the feedback's velocity
# (velocity_ranges)
SHIFT_ERROR_FRACTION = 0.5
# rad/s: the velocity_range of a joint whose velocity moves no observer's model (a wrist roll),
# beyond any velocity a joint reaches (1 rad a tick at 1 kHz)
MAX_VELOCITY_RANGE = 1e3
RANGE_MARGIN = 0.2           # rad beyond a joint's range where a reading becomes suspect ...
# ... and how far from its observer's prediction such a reading may be and still be the
# joint's true angle: an encoder that followed its joint out of the range (a joint running away
# behind a stuck reading) is off its prediction by the observer's tracking lag (measured below
# 1 mrad on the elbow running away at 11.6 rad/s behind a stuck primary,
# tests/test_sensor_ftc.py), while an out-of-range fault jumps there (the campaign's lie
# 7-10 rad beyond the range).  Without it, the healthy encoder of a runaway joint is latched
# failed on the range alone.
RANGE_JUMP = 1.0
OBSERVERS = ("linear", "super_twisting")
OBSERVER_BANDWIDTH = 80.0     # rad/s, the linear observers' triple pole
# The linear observers' dead band, in encoder counts: an output error within +-this corrects
# nothing (codegen/observers.py), so the quantisation stops reaching the velocity estimate and
# the torque; it is open while the joint's reference moves (codegen/ftc_tick.py).  Chosen on
# `make campaign` (2000 runs, seed 1), where it trades torque chatter against fault-free
# tracking: at 0, 1/3 and 1/2 count the largest fault-free chatter is 0.359, 0.294 and
# 0.283 N m, the p90 worst-joint RMS 0.395, 0.519 and 0.571 mrad, and the abrupt actuator
# faults' p90 post-fault RMS 2.95, 2.96 and 2.97 mrad.  At 1/3: 0.283 N m on seed 2, 0.295 with
# model error (campaigns/ed7220c_model_error.toml).
OBSERVER_DEADBAND_COUNTS = 1.0 / 3.0
ENCODER_COUNTS_PER_DEGREE = 48.0   # the ED-7220C's encoders: the scenarios' and campaigns' default
ENCODER_QUANTUM = float(np.radians(1.0 / ENCODER_COUNTS_PER_DEGREE))   # rad
ENCODER_NOISE = 1e-4          # rad, per encoder


def linear_observer_gains(n: int, omega=OBSERVER_BANDWIDTH):
    """l1, l2, l3 of the extended-state observer with its three poles at -omega:
    (s + omega)^3 = s^3 + 3 omega s^2 + 3 omega^2 s + omega^3."""
    omega = np.broadcast_to(np.asarray(omega, dtype=float), (n,))
    return 3 * omega, 3 * omega**2, omega**3


def detection_threshold(q_quantum: float, noise_std: float) -> float:
    """The smallest |y_p - y_b| two healthy encoders never reach: each reading is the angle
    plus its noise, rounded to a count, so |D| <= |noise_p - noise_b| + one count, and the
    noise difference stays within 7 standard deviations (sqrt(2) sigma) in 1e11 samples;
    one more count of margin."""
    return 2 * q_quantum + 7 * np.sqrt(2) * noise_std


def residual_threshold(q_quantum: float, noise_std: float) -> float:
    """The largest gap |R| - |R_other| between two healthy encoders' residuals, with margin:
    each residual is the reading's rounding and noise plus the observer's own ripple
    (about one count at OBSERVER_BANDWIDTH), so four counts and 10 sigma."""
    return 4 * q_quantum + 10 * noise_std


def adaptation_deadzone(q_quantum: float, noise_std: float) -> float:
    """|q_fb - q_d| up to which rho_hat holds (the tick's adapt_deadzone): half a count of
    rounding and three noise sigmas, what a reading can be off the true angle by.  Below it the
    error is the encoder's, not the loop's, and adapting on it only trades rho_hat against f_hat."""
    return q_quantum / 2 + 3 * noise_std


def tick_params(robot, controller: ControllerParams, threshold=None, observer: str = "linear",
                q_quantum: float = ENCODER_QUANTUM, noise_std: float = ENCODER_NOISE, **changes):
    """Firmware-tick parameters around `controller` (docs/sensor_ftc.md explains each).

    Parameters
    ----------
    robot : Robot
        The loaded robot.
    controller : ControllerParams
        The law's gains (gains_for_bandwidth).
    threshold : float or array_like, optional
        None: the detection and residual thresholds derived from `q_quantum` and `noise_std`
        (detection_threshold, residual_threshold); a number (the paper's 0.22 rad) sets both.
    observer : {"linear", "super_twisting"}
        Linear extended-state observers at -OBSERVER_BANDWIDTH, or the paper's super-twisting
        observer with gains from f+ (observer_gains).
    q_quantum : float
        The encoder's count, rad.
    noise_std : float
        The encoder noise, rad.
    **changes
        Any TickParams field, e.g. sensor_ftc=False.

    Returns
    -------
    TickParams
    """
    from .controller import TickParams

    if observer not in OBSERVERS:
        raise ValueError(f"observer must be one of {OBSERVERS}, got {observer!r}")
    n = robot.n
    full = lambda v: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
    if observer == "linear":
        l1, l2, l3 = linear_observer_gains(n)
    else:
        (l1, l2), l3 = observer_gains(robot), np.zeros(n)
    if threshold is None:
        disagree = full(detection_threshold(q_quantum, noise_std))
        residual = full(residual_threshold(q_quantum, noise_std))
    else:
        disagree = residual = full(threshold)
    f_plus = unknown_input_bound(robot)
    friction_error = own_friction_error(robot)
    injection = np.maximum(INJECTION_FRACTION * f_plus, friction_error)
    model = np.maximum(MODEL_FRACTION * f_plus, 2 * friction_error)
    deadband = full(OBSERVER_DEADBAND_COUNTS * q_quantum if observer == "linear" else 0.0)
    params = TickParams(controller, obs_l1=l1, obs_l2=l2, obs_l3=l3, obs_deadband=deadband,
                        thr_residual=residual, thr_disagree=disagree,
                        thr_injection=injection, thr_model=model, linear_range=linear_ranges(robot, model),
                        velocity_range=velocity_ranges(robot, model),
                        range_margin=full(RANGE_MARGIN), range_jump=full(RANGE_JUMP),
                        adapt_deadzone=full(adaptation_deadzone(q_quantum, noise_std)),
                        super_twisting=observer == "super_twisting")
    return params.with_(**changes) if changes else params


def pole_report(params: ControllerParams, dt: float | None = None) -> list[dict]:
    """Per joint: the decoupled adaptive loop's poles with natural frequency and damping
    (python-control's damp), and with dt the sampled-data loop's pole radius."""
    import control

    report = []
    for i in range(params.k1.size):
        wn, zeta, poles = control.damp(decoupled_ss(params, i), doprint=False)
        entry = {"joint": i, "poles": poles, "wn_rad_s": wn, "damping": zeta}
        if dt is not None:
            entry["discrete_radius"] = float(np.max(np.abs(control.poles(sampled_data_loop(params, i, dt)))))
        report.append(entry)
    return report
