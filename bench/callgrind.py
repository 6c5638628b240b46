"""Row 1, C cost: instructions per call under callgrind, which do not depend on the machine's load.

Our generated functions and one-call loops are built with bench/count_driver.c (gcc -O2) and
counted with R and with 0 calls, so start-up cancels: (Ir(R) - Ir(0)) / R, on the inputs the
cases (cases.py) met; Pinocchio's C++ ABA, RNEA and CRBA the same way
(bench/pinocchio_driver.cpp).  Valgrind is apt-installed when missing and we are root.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from cases import (DT, FTC_PER_ENCODER, FTC_PER_JOINT, INPUT_TICKS, REPO, ClosedLoopCase, FtcCase,
                   ftc_tick_inputs, input_ticks_label, tick_inputs)
from table import Row, against

CALLGRIND_FUNCTIONS = ("controller_step", "forward_dynamics", "plant_step", "mass_matrix",
                       "coriolis_matrix", "gravity")
INSTRUCTION_TARGETS = {"controller_step": 3000, "forward_dynamics": 2500, "ftc_tick": 4000}


def ensure_valgrind() -> str | None:
    """Path of valgrind, apt-installing it when missing and allowed; None if unavailable."""
    found = shutil.which("valgrind")
    if found or os.geteuid() != 0 or not shutil.which("apt-get"):
        return found
    print("valgrind missing: apt-get install valgrind ...", file=sys.stderr)
    subprocess.run("apt-get update -qq && apt-get install -y -qq valgrind", shell=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return shutil.which("valgrind")


def callgrind_total(valgrind: str, exe: Path, reps: int, *args: str) -> int:
    out = exe.with_name(f"{exe.name}.{reps}.callgrind")
    subprocess.run([valgrind, "--tool=callgrind", f"--callgrind-out-file={out}", str(exe), str(reps), *args],
                   check=True, capture_output=True, env={**os.environ, "LD_BIND_NOW": "1"})
    for line in out.read_text().splitlines():
        if line.startswith("summary:"):
            return int(line.split()[1])
    raise RuntimeError(f"no summary line in {out}")


def dump_total(dump: Path) -> int:
    """The instructions of one callgrind dump."""
    return next(int(line.split()[1]) for line in dump.read_text().splitlines() if line.startswith("summary:"))


def build_driver(folder: Path, exe: Path, *defines: str) -> Path:
    """bench/count_driver.c with the generated C of `folder`, gcc -O2."""
    cmd = ["gcc", "-O2", *(f"-D{d}" for d in defines), f'-DHEADER="{folder.name}.h"', f"-I{folder}",
           str(REPO / "bench" / "count_driver.c"), *map(str, sorted(folder.glob("*.c"))), "-lm",
           "-o", str(exe)]
    subprocess.run(cmd, check=True, capture_output=True)
    return exe


def write_inputs(path: Path, robot, short: str, records: list[list]) -> Path:
    """count_driver's input file: per record, every input's values in order, native doubles."""
    shapes = [np.prod(i["shape"]) for i in robot.manifest["functions"][f"{robot.name}_{short}"]["inputs"]]
    flat = []
    for record in records:
        values = [np.asarray(v, dtype=float).ravel() for v in record]
        if [v.size for v in values] != shapes:
            raise ValueError(f"{short}: input sizes {[v.size for v in values]}, manifest says {shapes}")
        flat.extend(values)
    np.concatenate(flat).tofile(path)
    return path


def write_closed_loop_case(path: Path, robot, io: dict) -> Path:
    """count_driver's -DCLOSED_LOOP case file (layout in bench/count_driver.c)."""
    ctrl = robot.manifest["controller"]
    header = [io["steps"], robot.n, robot.nx, ctrl["state_size"], ctrl["diag_size"], ctrl["param_count"],
              io["dt"], io["friction"], io["q_quantum"]]
    names = ("x0", "xc0", "p", "ref", "f_add", "loe", "q_noise", "v_noise")
    np.concatenate([np.array(header, dtype=float)] + [io[k].ravel() for k in names]).tofile(path)
    return path


def write_ftc_loop_case(path: Path, robot, io: dict) -> Path:
    """count_driver's -DFTC_LOOP case file (layout in bench/count_driver.c)."""
    tick = robot.manifest["controller"]["tick"]
    header = [io["steps"], robot.n, robot.nx, tick["state_size"], tick["diag_size"], tick["param_count"],
              io["dt"], io["friction"], io["q_quantum"]]
    names = ("x0", "s0", "p", "ref", *FTC_PER_JOINT, *FTC_PER_ENCODER)
    np.concatenate([np.array(header, dtype=float)] + [io[k].ravel() for k in names]).tofile(path)
    return path


def instructions_per_call(valgrind: str, folder: Path, fn: str, reps: int, tmp: Path,
                          inputs: Path) -> float:
    exe = build_driver(folder, tmp / fn, f"FN={fn}")
    return (callgrind_total(valgrind, exe, reps, str(inputs))
            - callgrind_total(valgrind, exe, 0, str(inputs))) / reps


def function_row(valgrind: str | None, robot, short: str, records: list[list], reps: int, tmp: Path,
                 source: str, extra: str = "") -> tuple[Row, float | None]:
    """The 'instructions/call' row of <robot>_<short> on `records` (input lists, manifest order);
    source says where they come from, extra is appended to the notes."""
    fn = f"{robot.name}_{short}"
    limit = INSTRUCTION_TARGETS.get(short)
    target = f"≤ {limit:,}" if limit else "—"
    quantity = f"`{fn}` instructions/call"
    if valgrind is None:
        return Row("1 C cost", quantity, "valgrind not available", target), None
    inputs = write_inputs(tmp / f"{short}.in", robot, short, records)
    try:
        count = instructions_per_call(valgrind, robot.folder, fn, reps, tmp, inputs)
    except (subprocess.CalledProcessError, RuntimeError) as exc:
        return Row("1 C cost", quantity, "failed", target, str(exc).splitlines()[0]), None
    sx = robot.manifest["functions"][fn].get("sx_instructions")
    notes = f"gcc -O2, callgrind, {reps} calls cycling over {source}; {sx} CasADi SX ops"
    if limit:
        notes += "; " + against(count, limit)
    return Row("1 C cost", quantity, f"{count:,.0f}", target, notes + extra, count, "instr"), count


def measure_callgrind(robot, case: ClosedLoopCase, reps: int) -> tuple[list[Row], dict[str, float]]:
    """Instructions per call on inputs met by the closed loop at INPUT_TICKS."""
    valgrind = ensure_valgrind()
    rows, instr = [], {}
    points = [tick_inputs(robot, case, k) for k in INPUT_TICKS]
    with tempfile.TemporaryDirectory(prefix="bench-cg-") as tmp:
        for short in CALLGRIND_FUNCTIONS:
            row, count = function_row(valgrind, robot, short, [p[short] for p in points], reps, Path(tmp),
                                      f"the closed loop's inputs at {input_ticks_label()}")
            rows.append(row)
            if count is not None:
                instr[short] = count
    return rows, instr


def measure_ftc_tick_callgrind(robot, case: FtcCase, reps: int) -> tuple[Row, float | None]:
    """Instructions per call of <robot>_ftc_tick on inputs met by the FTC loop at INPUT_TICKS."""
    records = [ftc_tick_inputs(case, k) for k in INPUT_TICKS]
    res, fault = case.result, case.sensor_faults[0]
    replay = 0.0                     # the records reproduce the loop's ticks (through the Python wrapper)
    for k, record in zip(INPUT_TICKS, records):
        tau, s_next, _ = robot.functions["ftc_tick"](*record[:-1], case.io["dt"])
        replay = max(replay, np.abs(tau - res.tau[k]).max(), np.abs(s_next - res.s[k + 1]).max())
    after = sum(k * DT >= fault.t0 for k in INPUT_TICKS)
    source = (f"the FTC loop's inputs at {input_ticks_label()}; {after} of them after the joint-{fault.joint} "
              f"{fault.encoder} {fault.kind} fault at {fault.t0:g} s")
    extra = f"; records replay the loop's ticks (max |Δtau, Δs_next| {replay:.0e})"
    with tempfile.TemporaryDirectory(prefix="bench-cg-ftc-") as tmp:
        return function_row(ensure_valgrind(), robot, "ftc_tick", records, reps, Path(tmp), source, extra)


def loop_instructions_per_tick(valgrind: str, robot, define: str, case_file: Path, ticks: int,
                               tmp: Path) -> float:
    """(Ir(ticks) - Ir(0)) / ticks of count_driver built with -D<define> on case_file."""
    exe = build_driver(robot.folder, tmp / define.lower(), define, f"ROBOT={robot.name}")
    return (callgrind_total(valgrind, exe, ticks, str(case_file))
            - callgrind_total(valgrind, exe, 0, str(case_file))) / ticks


def loop_quantity(robot, loop: str) -> str:
    return f"`{robot.name}_{loop}` instructions/tick"


def count_loop(robot, loop: str, write_case, io: dict, ticks: int) -> tuple[Row | None, float | None]:
    """Instructions per tick of <robot>_<loop> (closed_loop or ftc_loop) over the first `ticks`
    ticks of the case file write_case(path, robot, io) writes: (None, the count), or (the row
    that says why there is none, None)."""
    valgrind = ensure_valgrind()
    if valgrind is None:
        return Row("1 C cost", loop_quantity(robot, loop), "valgrind not available"), None
    with tempfile.TemporaryDirectory(prefix=f"bench-{loop}-") as tmp:
        case_file = write_case(Path(tmp) / "case.bin", robot, io)
        try:
            return None, loop_instructions_per_tick(valgrind, robot, loop.upper(), case_file, ticks, Path(tmp))
        except (subprocess.CalledProcessError, RuntimeError) as exc:
            return Row("1 C cost", loop_quantity(robot, loop), "failed", "—", str(exc).splitlines()[0]), None


def measure_closed_loop_callgrind(robot, case: ClosedLoopCase, ticks: int,
                                  instr: dict[str, float]) -> tuple[Row, float | None]:
    """Instructions per tick of <robot>_closed_loop over the first `ticks` ticks of the case."""
    missing, per_tick = count_loop(robot, "closed_loop", write_closed_loop_case, case.io, ticks)
    if missing:
        return missing, None
    notes = f"gcc -O2, callgrind, the first {ticks:,} ticks of the row-2 simulation"
    if "controller_step" in instr and "plant_step" in instr:
        parts = instr["controller_step"] + instr["plant_step"]
        notes += (f"; controller_step + plant_step rows: {parts:,.0f}, so sensing, fault "
                  f"application and loop cost {per_tick - parts:,.0f}")
    return (Row("1 C cost", loop_quantity(robot, "closed_loop"), f"{per_tick:,.0f}", "—", notes, per_tick, "instr"),
            per_tick)


def measure_ftc_loop_callgrind(robot, case: FtcCase, ticks: int, tick_instr: float | None,
                               instr: dict[str, float]) -> tuple[Row, float | None]:
    """Instructions per tick of <robot>_ftc_loop over the first `ticks` ticks of the FTC case."""
    missing, per_tick = count_loop(robot, "ftc_loop", write_ftc_loop_case, case.io, ticks)
    if missing:
        return missing, None
    fault = case.sensor_faults[0]
    notes = (f"gcc -O2, callgrind, the first {ticks:,} ticks of the row-2 full-FTC simulation"
             f"{' (the sensor fault at ' + format(fault.t0, 'g') + ' s included)' if ticks * DT > fault.t0 else ''}")
    if tick_instr is not None and "plant_step" in instr:
        parts = tick_instr + instr["plant_step"]
        notes += (f"; ftc_tick + plant_step rows: {parts:,.0f}, so the encoder model (gain, noise, offset, "
                  f"quantisation, stuck, NaN), actuator faults and loop cost {per_tick - parts:,.0f}")
    return Row("1 C cost", loop_quantity(robot, "ftc_loop"), f"{per_tick:,.0f}", "—", notes, per_tick, "instr"), per_tick


def pinocchio_build_flags() -> list[str] | None:
    """g++ flags for Pinocchio's headers from the `pin` wheel (its cmeel prefix) and Eigen
    (the wheel's, casadi's or Debian's), or None if either is missing."""
    try:
        import pinocchio
    except ImportError:
        return None
    prefix = next((p for p in Path(pinocchio.__file__).parents if p.name == "cmeel.prefix"), None)
    eigen = [prefix / "include" / "eigen3"] if prefix else []
    try:
        import casadi
        eigen.append(Path(casadi.__file__).parent / "include" / "eigen3")
    except ImportError:
        pass
    eigen.append(Path("/usr/include/eigen3"))
    eigen_dir = next((e for e in eigen if (e / "Eigen" / "Core").exists()), None)
    if prefix is None or eigen_dir is None:
        return None
    # the compile definitions of the wheel's pinocchio CMake target, and NDEBUG as in its
    # release build (Eigen's and Pinocchio's argument checks off)
    defines = ["BOOST_MPL_LIMIT_LIST_SIZE=30", "BOOST_MPL_LIMIT_VECTOR_SIZE=30",
               "BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "BOOST_FUSION_INVOKE_MAX_ARITY=12", "NDEBUG"]
    return [f"-I{prefix / 'include'}", f"-I{eigen_dir}", *(f"-D{d}" for d in defines)]


def pinocchio_driver(flags: list[str]) -> Path:
    """bench/pinocchio_driver.cpp built with g++ -O2 (minutes: Pinocchio's headers are heavy),
    cached beside ftc_core's libraries by the hash of the source, the flags and the compiler."""
    import fcntl
    import hashlib

    from ftc_core.build import cache_dir

    source = REPO / "bench" / "pinocchio_driver.cpp"
    cmd = ["g++", "-O2", "-std=c++17", *flags, str(source)]
    version = subprocess.run(["g++", "--version"], capture_output=True, text=True).stdout
    # the source by name and bytes, not by path: a copy of the tree run with the same headers reuses the build
    key = [*cmd[:-1], source.name, version]
    digest = hashlib.sha256("\0".join(key).encode() + source.read_bytes()).hexdigest()[:20]
    exe = cache_dir() / f"bench-pinocchio-driver-{digest}"
    exe.parent.mkdir(parents=True, exist_ok=True)
    with open(exe.with_name(exe.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)          # a concurrent bench waits for this build
        if exe.exists():
            return exe
        tmp = exe.with_name(exe.name + f".{os.getpid()}.tmp")
        print("bench: compiling bench/pinocchio_driver.cpp (once, minutes) ...", file=sys.stderr)
        proc = subprocess.run([*cmd, "-o", str(tmp)], capture_output=True, text=True)
        if proc.returncode:
            tmp.unlink(missing_ok=True)
            error = next((line for line in proc.stderr.splitlines() if "error" in line), "?")[:200]
            raise RuntimeError(f"g++: {error}")
        os.replace(tmp, exe)
    return exe


def measure_pinocchio_callgrind(robot, robot_file: Path, case: ClosedLoopCase, reps: int,
                                instr: dict[str, float]) -> list[Row]:
    """Instructions per call of Pinocchio's C++ ABA, RNEA and CRBA (bench/pinocchio_driver.cpp,
    g++ -O2, the algorithms compiled from the wheel's headers) on the closed loop's inputs, as
    our functions are counted."""
    from codegen.robot_description import load_robot
    from peers import arm_file_doubles

    valgrind, flags = ensure_valgrind(), pinocchio_build_flags()
    algos = {"aba": ("forward_dynamics", "ABA"), "rnea": ("forward_dynamics", "RNEA"), "crba": ("mass_matrix", "CRBA")}
    quantity = "Pinocchio C++ {} instructions/call (same arm)"
    missing = "valgrind not available" if valgrind is None else ("pin (Pinocchio) not installed" if flags is None else "")
    if missing:
        return [Row("1 C cost", quantity.format(label), missing) for _, label in algos.values()]
    n = robot.n
    rows = []
    try:
        exe = pinocchio_driver(flags)
    except RuntimeError as exc:
        return [Row("1 C cost", quantity.format(label), "failed", "—", str(exc)) for _, label in algos.values()]
    with tempfile.TemporaryDirectory(prefix="bench-pin-") as tmp:
        tmp = Path(tmp)
        arm = tmp / "arm.bin"
        arm_file_doubles(load_robot(robot_file)).tofile(arm)
        records = []
        for k in INPUT_TICKS:
            x, applied = case.result.x[k], case.result.applied_torque[k]
            q, qd = x[:n], x[n:2 * n]
            qdd = robot.forward_dynamics(q, qd, applied, np.zeros(n), 0.0)
            records.append((q, qd, applied, qdd))
        for algo, (ours, label) in algos.items():
            points = tmp / f"{algo}.bin"
            np.concatenate([np.concatenate([q, qd, qdd if algo == "rnea" else applied])
                            for q, qd, applied, qdd in records]).tofile(points)
            def total(calls: int) -> int:           # the driver's command line: ALGO REPS ARM POINTS
                out = tmp / f"{algo}.{calls}.callgrind"
                subprocess.run([valgrind, "--tool=callgrind", f"--callgrind-out-file={out}", str(exe), algo,
                                str(calls), str(arm), str(points)], check=True, capture_output=True,
                               env={**os.environ, "LD_BIND_NOW": "1"})
                return dump_total(out)
            count = (total(reps) - total(0)) / reps
            notes = (f"g++ -O2 -DNDEBUG, the `pin` wheel's headers, callgrind, {reps:,} calls cycling over the closed "
                     f"loop's inputs at {input_ticks_label()} (frictionless; RNEA at our qdd)")
            if ours in instr:
                notes += f"; our `{robot.name}_{ours}` row: {instr[ours]:,.0f} = {instr[ours] / count:.2f}x"
            rows.append(Row("1 C cost", quantity.format(label), f"{count:,.0f}", "—", notes, count, "instr"))
    return rows


PROTOTYPE = "quoted: the prototype's figures, toolchain_notes.md (shared/reference)"


def reference_rows(fd_instr: float | None) -> list[Row]:
    """The prototype figures from the toolchain notes; compared with this run's figures in the notes."""
    def vs(ref: float) -> str:
        return f"this FD: {fd_instr / ref:.2f}x" if fd_instr else ""
    return [
        Row("1 C cost", "naive SymPy Lagrangian FD (prototype)", "~7,400 instr", "—", vs(7400), 7400, "instr",
            PROTOTYPE),
        Row("1 C cost", "recursive Newton-Euler in CasADi (prototype)", "~2,200 instr", "—", vs(2200), 2200,
            "instr", PROTOTYPE),
    ]
