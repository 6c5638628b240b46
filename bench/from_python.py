"""Row 3, calls from Python (wall times, µs): every generated function through the robot's
CPython extension, single and batch, against the peers' calls on the same arm, interleaved in
one run so that all share the machine's load; and row 6, the peers' models (bench/peers.py)
checked against ours."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from cases import INPUT_TICKS, ClosedLoopCase, FtcCase, Motion, function_inputs
from table import Row
from walltime import best_time, per_call_us

BATCH_POINTS = 1_000                    # points per timed batch call
SHORT_LOOP = 500                        # calls per timed loop of single calls
# our function: (the peer's call it is held against, the peer key in peer_calls)
PEER_OF = {"mass_matrix": "pin.crba", "forward_dynamics": "pin.aba", "gravity": "pin.computeGeneralizedGravity",
           "coriolis_matrix": "pin.computeCoriolisMatrix"}
SINGLE_TARGET = 0.5                     # x the peer's single call (issue 15)


def peer_calls(robot, motion: Motion, pinocchio, toolbox) -> dict:
    """The peers' single calls from Python at the point our single-call rows use."""
    n = robot.n
    q, qd = motion.q0, 0.3 * np.ones(n)
    tau = robot.gravity(q)
    calls = {}
    if pinocchio is not None:
        pin, model, data = pinocchio.pin, pinocchio.model, pinocchio.data
        calls.update({"pin.aba": lambda: pin.aba(model, data, q, qd, tau),
                      "pin.crba": lambda: pin.crba(model, data, q),
                      "pin.rnea": lambda: pin.rnea(model, data, q, qd, qd),
                      "pin.computeGeneralizedGravity": lambda: pin.computeGeneralizedGravity(model, data, q),
                      "pin.computeCoriolisMatrix": lambda: pin.computeCoriolisMatrix(model, data, q, qd)})
    if toolbox is not None:
        calls["rtb rne"] = lambda: toolbox.robot.rne(q, qd, qd)
    return calls


def interleaved_per_call_us(calls: dict, counts: dict, repeats: int) -> dict[str, float]:
    """Best µs per call of each entry over `repeats` short loops (counts[name] calls, else
    counts["default"]), the entries' loops interleaved so that all share the machine's load."""
    best = {name: float("inf") for name in calls}
    for _ in range(repeats):
        for name, fn in calls.items():
            best[name] = min(best[name], per_call_us(fn, counts.get(name, counts["default"]), 1))
    return best


def measure_python(robot, motion: Motion, case: ClosedLoopCase, ftc_case: FtcCase, pinocchio, toolbox,
                   calls: int, repeats: int) -> tuple[list[Row], float, float]:
    """Single calls from Python of every generated function and of the peers, timed in one
    interleaved run; our batch forms per point; Pinocchio's batch as a Python loop."""
    n = robot.n
    q, qd, z = motion.q0, 0.3 * np.ones(n), 1e-4 * np.ones(robot.nz)
    tau = robot.gravity(q)
    points = function_inputs(robot, case, ftc_case, INPUT_TICKS[len(INPUT_TICKS) // 2])
    ours = {"robot.mass_matrix": lambda: robot.mass_matrix(q),
            "robot.forward_dynamics": lambda: robot.forward_dynamics(q, qd, tau, z),
            "robot.gravity": lambda: robot.gravity(q),
            "robot.coriolis_matrix": lambda: robot.coriolis_matrix(q, qd)}
    for name, args in points.items():
        ours[name] = (lambda f, a: lambda: f(*a))(robot.functions[name], args)
    theirs = peer_calls(robot, motion, pinocchio, toolbox)
    # short loops, many of them: on a loaded machine the best of many short loops is the one
    # least disturbed by other processes
    loops = max(repeats, calls // SHORT_LOOP)
    best = interleaved_per_call_us({**ours, **theirs}, {"default": SHORT_LOOP, "rtb rne": SHORT_LOOP // 10}, loops)
    batch = {}                      # many short batches: the best is the least disturbed by load
    for name, args in points.items():
        f = robot.functions[name]
        stacked = [np.repeat(np.asarray(a, dtype=float).reshape(1, -1), BATCH_POINTS, axis=0) for a in args]
        batch[name] = best_time(lambda: f(*stacked), loops) / BATCH_POINTS * 1e6
    rows = []
    for short, peer in PEER_OF.items():
        us, c_us = best[f"robot.{short}"], batch[short]
        call = {"mass_matrix": "(q)", "forward_dynamics": "(q, qd, tau, z)", "gravity": "(q)",
                "coriolis_matrix": "(q, qd)"}[short]
        if peer in best:
            ratio = us / best[peer]
            rows.append(Row("3 Python", f"`robot.{short}{call}`, single call", f"{us:.2f} µs",
                            f"≤ {SINGLE_TARGET:g}x `{peer}`",
                            f"`{peer}` {best[peer]:.2f} µs in the same run: {ratio:.2f}x "
                            f"({'ok' if ratio <= SINGLE_TARGET else 'MISSED'}); our C per point (batch) "
                            f"{c_us:.3f} µs, so Python adds {us - c_us:.2f} µs; best of {loops} loops of "
                            f"{SHORT_LOOP}, interleaved with the peer's", us, "us"))
        else:
            rows.append(Row("3 Python", f"`robot.{short}{call}`, single call", f"{us:.2f} µs", "—",
                            f"{peer} not installed; C per point {c_us:.3f} µs", us, "us"))
    aba = best.get("pin.aba")
    for name in points:
        us, c_us = best[name], batch[name]
        overhead = us - c_us
        notes = (f"C per point {c_us:.3f} µs (batch of {BATCH_POINTS:,}), Python adds {overhead:.2f} µs")
        target = "—"
        if aba:
            target = f"adds ≤ {SINGLE_TARGET:g}x `pin.aba`"
            notes += (f" = {overhead / aba:.2f}x the whole `pin.aba` call ({aba:.2f} µs) "
                      f"({'ok' if overhead <= SINGLE_TARGET * aba else 'MISSED'})")
        rows.append(Row("3 Python", f"`robot.functions[\"{name}\"](...)`, single call", f"{us:.2f} µs", target,
                        notes + "; inputs from the closed-loop case at 5 s", us, "us"))
    for name in points:
        rows.append(Row("3 Python", f"`robot.functions[\"{name}\"]` batch of {BATCH_POINTS:,}, per point",
                        f"{batch[name]:.3f} µs", "—",
                        f"one C loop; {best[name] / batch[name]:.0f}x cheaper per point than single calls",
                        batch[name], "us"))
    for peer, us in best.items():
        if peer in theirs:
            version = (pinocchio.version if peer.startswith("pin") else toolbox.version)
            rows.append(Row("3 Python", f"`{peer}`, single call ({'pin' if peer.startswith('pin') else 'roboticstoolbox-python'} "
                            f"{version}, same arm)", f"{us:.2f} µs", "—",
                            "same point and run as our rows; the peer's model checked against ours (row 6)", us, "us"))
    if pinocchio is not None:
        rows.append(pin_batch_loop_row(robot, pinocchio, repeats, batch["forward_dynamics"]))
    return rows, best["robot.forward_dynamics"], batch["forward_dynamics"]


def pin_batch_loop_row(robot, pinocchio, repeats: int, our_batch_us: float) -> Row:
    """Pinocchio has no batch call from Python: a Python loop of pin.aba over the points."""
    rng = np.random.default_rng(0)
    lim = robot.limits
    k = 1_000
    Q = lim.q_min + (lim.q_max - lim.q_min) * rng.random((k, robot.n))
    V, T = rng.normal(size=(k, robot.n)), rng.normal(size=(k, robot.n))
    pin, model, data = pinocchio.pin, pinocchio.model, pinocchio.data

    def loop():
        for i in range(k):
            pin.aba(model, data, Q[i], V[i], T[i])
    us = best_time(loop, repeats) / k * 1e6
    return Row("3 Python", f"`pin.aba` batch: a Python loop over {k:,} points, per point", f"{us:.2f} µs", "—",
               f"Pinocchio has no batch call from Python; ours (one C loop) {our_batch_us:.3f} µs per point, "
               f"{us / our_batch_us:.0f}x less", us, "us")


def load_peers(robot, robot_file: Path) -> tuple[object, object, list[Row]]:
    """Pinocchio and the Robotics Toolbox built from the robot file (bench/peers.py), each None
    if not installed, and the rows saying how closely each agrees with our model."""
    from codegen.robot_description import load_robot
    import peers

    desc = load_robot(robot_file)
    built, rows = {}, []
    for key, cls, package in (("pin", peers.Pinocchio, "pin"), ("rtb", peers.Toolbox, "roboticstoolbox-python")):
        try:
            built[key] = cls(desc)
        except ImportError as exc:
            built[key] = None
            rows.append(Row("6 peers", f"{package} model of {robot.name}", "not installed", "—", str(exc)))
    worst = peers.check(robot, built["pin"], built["rtb"])
    for name, value in worst.items():
        rows.append(Row("6 peers", f"{name} vs ours, max |Δ|", f"{value:.1e}", "—",
                        "20 random states within the joint limits, frictionless; the arm from the same robot "
                        "file's DH table (bench/peers.py)", value, ""))
    return built["pin"], built["rtb"], rows
