"""Scenario files, compiled-in parameters and the size/stack/time report of the servo firmware.

Every command takes --robot NAME (default ed7220c): the generated/<NAME>/ model the firmware runs.

    fwtool.py scenario OUT.txt [--duration S] [--no-fault] [--law controller_step|ftc_tick]
        the default scenario (below) as a scenario file for the host build (host/sim_plant.h)
    fwtool.py compare OUT.txt HOST.csv [--duration S] [--no-fault] [--law ...]
        runs ftc_core.simulate (simulate_ftc) on the same scenario, prints the largest difference
    fwtool.py header OUT.h
        ftc_params.h for the target build: the parameter vector of each law (default gains),
        the set-point generator's sinusoids and the fault, as float/double initialisers
    fwtool.py report --elf F --su DIR --tick NAME [--tick NAME] [--qemu-log F] [--mhz 168] [--cpi 2]
        text/data/bss, stack usage, instruction counts and the time estimate (stdlib only)
    fwtool.py figures --json R.json [--json R2.json] --out FIGURES.md
        the figures file from the report JSON of each law

The default scenario of every robot: a 3 s window of sinusoids per joint (offset, amplitude,
frequency, one fade-in ramp: what the target's set-point generator in arm/hal_mps2.c computes),
an abrupt additive actuator fault at 2 s (a constant torque on one joint, what its plant model
injects), default gains gains_for_bandwidth(robot, 60, dt=1e-3), friction on, no encoder
quantisation, no noise (the host build must equal ftc_core.simulate exactly).

Where its numbers come from:
- ed7220c: typed below (ED7220C): a smooth five-joint sinusoid faded in over 0.5 s and a +5 N m
  elbow fault.  FIGURES.md's figures and the tests' bounds were measured on exactly this.
- any other robot: read from the robot's own shipped scenario, scenarios/<robot>/actuator_fault.toml
  (ftc_core.scenario.load validates it: joint names, range and speed limits).  Its references
  (sinusoid, or hold = a sinusoid of amplitude 0) and the magnitude and joint of its first
  actuator fault (kind abrupt) are taken as they are; only the fault time moves to the window's
  2 s (the file's run is longer).  Its sensing (quantisation, noise) is not used.
Why the file and not a scenario made up from the joint limits: the file is the robot's reviewed
working pose and fault (the UR5's documents its 45 N m as 30 % of the elbow's tau_max, and
`ftc run` checks claims on it), whereas the centre of a +-2 pi range is not a pose anyone runs;
and no number is typed here twice.  A robot without such a file is refused, naming the file.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))   # elf_report, beside this file
from elf_report import (body_of, call_graph, cycles, disassembly, frame, measured, stack_usage,  # noqa: E402
                        symbols, tool, worst_stack)

ROOT = Path(__file__).resolve().parents[3]
ROBOT = "ed7220c"          # the default robot
DT = 1e-3
BANDWIDTH = 60.0
DURATION = 3.0             # s, the firmware's window (FW_TICKS = 3000 in mk/firmware.mk)
FAULT_T0 = 2.0             # s, the fault time in that window, every robot
# The ED-7220C's scenario, per joint: offset rad, amplitude rad, frequency Hz (peak speed below qd_max)
ED7220C = {"sinusoids": [(0.0, 0.5, 0.25), (-0.6, 0.4, 0.3), (0.8, 0.5, 0.2), (1.0, 0.6, 0.35), (0.0, 1.0, 0.25)],
           "ramp": 0.5, "fault": {"joint": 2, "kind": "abrupt", "t0": FAULT_T0, "magnitude": 5.0},
           "source": "examples/firmware/tools/fwtool.py (ED7220C)"}
TYPED = {"ed7220c": ED7220C}
SHIPPED = "scenarios/{robot}/actuator_fault.toml"   # the scenario of every other robot, under ROOT


# budgets of the law call with its callees on the Cortex-M4F (the 1 MiB / 128 KiB part of
# arm/mps2_an386.ld): text and deepest static stack.  The tick measured 34.6 KiB once its
# non-feeding observer got its own LuGre friction and the adaptation its holds.
TEXT_BUDGET_KIB = 40
STACK_BUDGET_BYTES = 4096
LAWS = ("controller_step", "ftc_tick")   # the generated function the firmware calls


def _fail(where: str, field: str, message: str):
    raise SystemExit(f"fwtool: {where}: {field}: {message}")


def firmware_scenario(robot: str = ROBOT) -> dict:
    """The default scenario's numbers for `robot`: sinusoids [(offset, amplitude, frequency)],
    ramp, fault (ActuatorFault fields) and source (where they come from); see the docstring."""
    if robot in TYPED:
        return TYPED[robot]
    path = ROOT / SHIPPED.format(robot=robot)
    where = SHIPPED.format(robot=robot)
    if not path.is_file():
        _fail(where, "file", f"missing: the firmware's default scenario of robot {robot!r} is read from "
                             f"it (or typed in fwtool.TYPED)")
    sys.path.insert(0, str(ROOT))
    from ftc_core import scenario as scen
    from ftc_core.trajectory import Hold, Sinusoid

    try:
        sc = scen.load(path)
    except scen.ScenarioError as error:
        raise SystemExit(f"fwtool: {error}") from None
    if sc.robot != robot:
        _fail(where, "robot", f"names {sc.robot!r}, expected {robot!r}")
    sinusoids, ramps = [], set()
    for joint, ref in zip(sc.joints, sc.references):
        if isinstance(ref, Hold):
            sinusoids.append((ref.value, 0.0, 0.0))
        elif isinstance(ref, Sinusoid) and ref.phase == 0.0:
            sinusoids.append((ref.offset, ref.amplitude, ref.frequency))
            ramps.add(ref.ramp)
        else:
            _fail(where, f"reference.{joint}", "the firmware's set-point generator runs only a hold or a "
                                               "sinusoid of phase 0")
    if len(ramps) > 1:
        _fail(where, "reference", f"the sinusoids have ramps {sorted(ramps)}: the firmware's set-point "
                                  "generator has one")
    actuator = [f for f in sc.faults if not f.is_sensor]
    if not actuator or actuator[0].model.kind != "abrupt" or actuator[0].model.t_end != float("inf"):
        _fail(where, "faults", "the first actuator fault must be abrupt and lasting (the target's plant "
                               "model adds a constant torque from the fault time on)")
    m = actuator[0].model
    return {"sinusoids": sinusoids, "ramp": ramps.pop() if ramps else 0.0,
            "fault": {"joint": int(m.joint), "kind": "abrupt", "t0": FAULT_T0, "magnitude": float(m.magnitude)},
            "source": f"`{where}` (its references, and its {actuator[0].joint} fault of {m.magnitude:g} N m "
                      f"moved to {FAULT_T0:g} s)"}


def scenario(duration: float = DURATION, fault: bool = True, law: str = "controller_step", robot: str = ROBOT):
    """(robot, references, faults, params) of the default scenario; params for `law`
    (ftc_tick: design.tick_params on the same controller gains)."""
    sys.path.insert(0, str(ROOT))
    import ftc_core
    from ftc_core.design import gains_for_bandwidth
    from ftc_core.faults import ActuatorFault
    from ftc_core.trajectory import Sinusoid

    fw = firmware_scenario(robot)
    model = ftc_core.load(robot)
    refs = [Sinusoid(o, a, f, ramp=fw["ramp"]) for o, a, f in fw["sinusoids"]]
    if len(refs) != model.n:
        _fail(fw["source"], "sinusoids", f"{len(refs)} joints, robot {robot!r} has {model.n}")
    faults = [ActuatorFault(**fw["fault"])] if fault else []
    params = gains_for_bandwidth(model, BANDWIDTH, dt=DT)
    if law == "ftc_tick":
        from ftc_core.design import tick_params
        params = tick_params(model, params)
    return model, refs, faults, params


def layout(robot, law: str = "controller_step") -> list:
    """The manifest's parameter layout of `law`."""
    ctrl = robot.manifest["controller"]
    return ctrl["tick"]["params"] if law == "ftc_tick" else ctrl["params"]


def simulate(duration: float = DURATION, fault: bool = True, law: str = "controller_step", robot: str = ROBOT):
    """ftc_core.simulate (ftc_tick: simulate_ftc) of the default scenario: (robot, params, result)."""
    from ftc_core import simulate as sim

    robot, refs, faults, params = scenario(duration, fault, law, robot)
    run = sim.simulate_ftc if law == "ftc_tick" else sim.simulate
    return robot, params, run(robot, refs, duration, params, dt=DT, faults=faults, q_quantum=0.0)


def _record(key: str, values) -> str:
    values = [float(v) for v in values]
    return f"{key} {len(values)} " + " ".join(repr(v) for v in values) + "\n"


def write_scenario(path: Path, robot, params, result, friction: bool = True, q_noise=None,
                   v_noise=None, law: str = "controller_step", encoder_add=None) -> None:
    """The scenario file of a finished ftc_core.simulate run (same inputs, tick by tick).
    encoder_add: (steps, 2n) added to the [primary, backup] readings (NaN fails a reading)."""
    steps = result.tau.shape[0]
    p = params.vector(layout(robot, law))
    text = ["ftc-scenario 1\n", _record("nq", [robot.n]), _record("steps", [steps]),
            _record("dt", [result.dt]), _record("friction", [1.0 if friction else 0.0]),
            _record("q_quantum", [0.0]), _record("x0", result.x[0]), _record("p", p),
            _record("ref", result.ref[:steps].ravel()), _record("f_add", result.fault_torque.ravel()),
            _record("loe", result.loe.ravel())]
    if q_noise is not None:
        text.append(_record("q_noise", q_noise.ravel()))
    if v_noise is not None:
        text.append(_record("v_noise", v_noise.ravel()))
    if encoder_add is not None:
        text.append(_record("encoder_add", encoder_add.ravel()))
    Path(path).write_text("".join(text))


def read_csv(path: Path):
    """The host program's CSV as {column block: array}: t, x, tau, s, diag."""
    import numpy as np

    lines = Path(path).read_text().splitlines()
    header = lines[0].split(",")
    data = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    blocks = {}
    for name in ("t", "x", "tau", "s", "diag"):
        cols = [i for i, h in enumerate(header) if re.fullmatch(rf"{name}\d*", h)]
        blocks[name] = data[:, cols[0]] if name == "t" else data[:, cols]
    return blocks


def compare(result, csv: Path, law: str = "controller_step") -> dict:
    """Largest absolute differences between a host run and the Python simulation."""
    import numpy as np

    host = read_csv(csv)
    state = result.s[1:] if law == "ftc_tick" else result.xc[1:]
    steps = result.tau.shape[0]
    if host["x"].shape[0] != steps:
        raise ValueError(f"{csv}: {host['x'].shape[0]} rows, expected {steps}")
    return {"x": float(np.max(np.abs(host["x"] - result.x[1:]))),
            "tau": float(np.max(np.abs(host["tau"] - result.tau))),
            "state": float(np.max(np.abs(host["s"] - state))),
            "diag": float(np.max(np.abs(host["diag"] - result.diag)))}


def _c_list(values) -> str:
    return "{" + ", ".join(f"FTC_REAL({float(v)!r})" for v in values) + "}"


def params_header(path: Path, name: str = ROBOT) -> None:
    robot, _, _, params = scenario(robot=name)
    vectors = {"CONTROLLER_STEP": params.vector(layout(robot))}
    if "tick" in robot.manifest["controller"]:
        _, _, _, tick = scenario(law="ftc_tick", robot=name)
        vectors["FTC_TICK"] = tick.vector(layout(robot, "ftc_tick"))
    fw = firmware_scenario(name)
    o, a, f = zip(*fw["sinusoids"])
    fault = fw["fault"]
    lines = [f"#define FTC_PARAMS_P_{name} {_c_list(v)}" for name, v in vectors.items()]
    p_lines = "\n".join(lines)
    text = f"""/* Compiled-in configuration of the target build, written by examples/firmware/tools/fwtool.py
 * (default gains: gains_for_bandwidth({name}, {BANDWIDTH}, dt={DT}); tick: design.tick_params on
 * them).  Do not edit. */
#ifndef FTC_PARAMS_H
#define FTC_PARAMS_H
#include "ftc_robot.h"
/* parameter vectors, manifest layout, one per control law */
{p_lines}
#ifdef FTC_APP_FTC_TICK
#define FTC_PARAMS_P FTC_PARAMS_P_FTC_TICK
#else
#define FTC_PARAMS_P FTC_PARAMS_P_CONTROLLER_STEP
#endif
#define FTC_PARAMS_DT FTC_REAL({DT!r})
/* set-point generator: offset + amplitude * b(t / ramp) * sin(2 pi f t), rad, Hz */
#define FTC_PARAMS_REF_OFFSET {_c_list(o)}
#define FTC_PARAMS_REF_AMPLITUDE {_c_list(a)}
#define FTC_PARAMS_REF_FREQUENCY {_c_list(f)}
#define FTC_PARAMS_REF_RAMP FTC_REAL({fw['ramp']!r})
/* actuator fault injected by the target's plant model: joint, start s, N m */
#define FTC_PARAMS_FAULT_JOINT {fault['joint']}
#define FTC_PARAMS_FAULT_T0 FTC_REAL({fault['t0']!r})
#define FTC_PARAMS_FAULT_TORQUE FTC_REAL({fault['magnitude']!r})
#endif
"""
    Path(path).write_text(text)


# ---- report (stdlib only; the ELF analysis in elf_report.py) -------------------------------
def report(args) -> None:
    prefix = args.prefix
    size_out = subprocess.run([tool(prefix, "size"), str(args.elf)], capture_output=True, text=True,
                              check=True).stdout.split("\n")[1].split()
    text, data, bss = (int(v) for v in size_out[:3])
    syms = symbols(tool(prefix, "nm"), args.elf)
    funcs = disassembly(tool(prefix, "objdump"), args.elf)
    stack = stack_usage(args.su)
    rows = {"elf": str(args.elf), "text": text, "data": data, "bss": bss, "functions": {}}
    print(f"ARM ELF {args.elf}: text {text} B, data {data} B, bss {bss} B (arm-none-eabi-size; "
          f"whole program: app, board HAL with its stand-in plant model, library, newlib)")
    for tick in args.tick:
        graph = call_graph(funcs, tick)
        work = body_of(funcs, tick)      # the law's own body (past a tail-call wrapper)
        own = frame(stack, work)
        worst, path = worst_stack(funcs, stack, tick)
        entry = {"bytes": syms.get(work, (0, 0))[1], "static_instructions": len(funcs.get(work, [])),
                 "vdiv_vsqrt": sum(mn in ("vdiv.f32", "vsqrt.f32") for mn, _ in funcs.get(work, [])),
                 "body": work,
                 "call_graph": graph, "call_graph_bytes": sum(syms.get(f, (0, 0))[1] for f in graph),
                 "call_graph_static_instructions": sum(len(funcs[f]) for f in graph),
                 "stack_bytes": own[0], "stack_kind": own[1], "worst_stack_static": worst,
                 "worst_stack_path": path}
        body = funcs.get(work, [])
        entry["cpi_model"] = sum(cycles(mn, ops) for mn, ops in body) / max(1, len(body))
        rows["functions"][tick] = entry
        print(f"{tick}{'' if work == tick else f' (a tail call to {work}, whose body follows)'}: "
              f"{entry['bytes']} B text, {entry['static_instructions']} instructions "
              f"(objdump -d), {entry['vdiv_vsqrt']} vdiv/vsqrt; stack frame {own[0]} B ({own[1]}, -fstack-usage)")
        print(f"  with callees ({', '.join(graph[1:]) or 'none'}): {entry['call_graph_bytes']} B = "
              f"{entry['call_graph_bytes'] / 1024:.1f} KiB text (target <= {TEXT_BUDGET_KIB} KiB), "
              f"{entry['call_graph_static_instructions']} instructions; deepest static stack {worst} B "
              f"({' > '.join(path)}; newlib callees have no .su and count 0)")
        print(f"  cycle model over its own instructions (Cortex-M4 TRM cycles, zero wait states): "
              f"CPI {entry['cpi_model']:.2f}")
    if args.qemu_log and Path(args.qemu_log).exists():
        m = measured(args.qemu_log)
        rows["qemu"] = m
        if "stack_used" in m:
            print(f"stack measured in qemu: {m['stack_used']} B of the {m.get('stack_size', 0)} B stack ever "
                  f"written (painted stack; whole program incl. newlib and interrupts; target <= {STACK_BUDGET_BYTES} B)")
        if m.get("ticks") and m.get("calib_counts"):
            per_count = m["calib_insns"] / m["calib_counts"]   # instructions per SysTick count
            rows["instructions_per_systick_count"] = per_count
            for key, label in (("law", f"law call ({args.tick[0]})"),
                               ("tick", "whole tick (sensors, set-point generator, law, torque)")):
                mean = m[f"{key}_counts"] / m["ticks"] * per_count
                peak = m[f"{key}_counts_max"] * per_count
                us = mean * args.cpi / args.mhz
                rows[f"{key}_instructions_mean"] = mean
                rows[f"{key}_instructions_max"] = peak
                rows[f"{key}_estimate_us"] = us
                print(f"{label}: {mean:.0f} instructions executed per tick (mean of {m['ticks']} ticks, "
                      f"max {peak:.0f}; qemu -icount, SysTick calibrated at {per_count:.1f} instructions/count)")
                model = rows["functions"][args.tick[0]]["cpi_model"]
                print(f"  estimated {us:.1f} us per tick at {args.mhz:g} MHz = instructions x CPI {args.cpi:g} "
                      f"(max {peak * args.cpi / args.mhz:.1f} us; target <= 50 us); with the zero-wait-state "
                      f"cycle model's CPI {model:.2f}: {mean * model / args.mhz:.1f} us")
    else:
        first = rows["functions"][args.tick[0]]
        us = first["call_graph_static_instructions"] * args.cpi / args.mhz
        print(f"no qemu run: static estimate {first['call_graph_static_instructions']} instructions x CPI "
              f"{args.cpi:g} / {args.mhz:g} MHz = {us:.1f} us (straight-line code, each callee once)")
        rows["law_estimate_us"] = us
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2) + "\n")


def _over_budget(data: list, laws: list, mhz: float, cpi: float) -> list:
    """The figures above their targets (the ED-7220C's budgets, unchanged for every robot)."""
    out = []
    for d, law in zip(data, laws):
        f = d["functions"][law]
        if f["call_graph_bytes"] > TEXT_BUDGET_KIB * 1024:
            out.append(f"`{law}` text {f['call_graph_bytes'] / 1024:.1f} KiB > {TEXT_BUDGET_KIB} KiB")
        if f["worst_stack_static"] > STACK_BUDGET_BYTES:
            out.append(f"`{law}` deepest static stack {f['worst_stack_static']} B > {STACK_BUDGET_BYTES} B")
        used = d.get("qemu", {}).get("stack_used", 0)
        if used > STACK_BUDGET_BYTES:
            out.append(f"`{law}` stack measured in qemu {used} B > {STACK_BUDGET_BYTES} B")
        if "law_instructions_mean" in d and d["law_instructions_mean"] * cpi / mhz > 50:
            out.append(f"`{law}` estimated {d['law_instructions_mean'] * cpi / mhz:.1f} µs > 50 µs")
    return out


def figures(reports: list[Path], out: Path, mhz: float, cpi: float, robot: str = ROBOT) -> None:
    """FIGURES.md (the default robot's) or FIGURES-<robot>.md, the one home of the firmware's
    figures of that robot, from the report JSON of each law."""
    data = [json.loads(Path(r).read_text()) for r in reports]
    laws = [next(iter(d["functions"])) for d in data]

    def row(label, cell):
        return f"| {label} | " + " | ".join(cell(d, d["functions"][law]) for d, law in zip(data, laws)) + " |"

    def est(d, f):
        if "law_instructions_mean" not in d:
            return "no qemu run"
        mean = d["law_instructions_mean"]
        return f"{mean * cpi / mhz:.1f} µs ({mean * f['cpi_model'] / mhz:.1f} µs at the cycle model's CPI {f['cpi_model']:.2f})"

    lines = ["# Firmware figures", "",
             "Written by `make firmware` (`fwtool.py figures`); do not edit by hand. Cortex-M4F, "
             "gcc -O2, float (`-Dcasadi_real=float`). The time is an estimate: the instructions "
             "executed in qemu (`-icount`) times a CPI; it was not measured on silicon.", "",
             "| | " + " | ".join(f"`{law}`" for law in laws) + " | target |",
             "|---|" + "---|" * len(laws) + "---|",
             row("ELF text / data / bss (whole program)", lambda d, f: f"{d['text']:,} / {d['data']:,} / {d['bss']:,} B") + " — |",
             row("law function: bytes, instructions (objdump), VDIV+VSQRT",
                 lambda d, f: f"{f['bytes']:,} B, {f['static_instructions']:,}, {f['vdiv_vsqrt']}") + " — |",
             row("law and its newlib callees, text", lambda d, f: f"{f['call_graph_bytes'] / 1024:.1f} KiB") + f" ≤ {TEXT_BUDGET_KIB} KiB |",
             row("stack: frame (-fstack-usage) / measured in qemu (whole program)",
                 lambda d, f: f"{f['stack_bytes']} B / {d.get('qemu', {}).get('stack_used', '—')} B") + f" ≤ {STACK_BUDGET_BYTES // 1024} KiB |",
             row("instructions executed per law call (qemu -icount)",
                 lambda d, f: f"{d.get('law_instructions_mean', float('nan')):,.0f}") + " — |",
             row(f"estimated time per call at {mhz:g} MHz, CPI {cpi:g}", est) + " ≤ 50 µs |", ""]
    if robot != ROBOT:   # the default robot's FIGURES.md stays as it was
        over = _over_budget(data, laws, mhz, cpi)
        lines[0] = f"# Firmware figures: {robot}"
        lines[4:4] = [f"Robot `{robot}` (`generated/{robot}/`, `make firmware FW_ROBOT={robot}`); default "
                      f"scenario from {firmware_scenario(robot)['source']}. The targets are the "
                      f"{ROBOT}'s budgets, not changed for this robot; the ELF links into the 1 MiB flash / 128 KiB "
                      f"RAM of `arm/mps2_an386.ld`. "
                      + ("Over target: " + "; ".join(over) + "." if over else "Every figure is within its target."),
                      ""]
    out.write_text("\n".join(lines))
    print(f"firmware figures written to {out}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--robot", default=ROBOT, help=f"the generated/<robot>/ model (default {ROBOT})")
    for name in ("scenario", "compare"):
        s = sub.add_parser(name, parents=[common])
        s.add_argument("out")
        if name == "compare":
            s.add_argument("csv")
        s.add_argument("--duration", type=float, default=DURATION)
        s.add_argument("--no-fault", action="store_true")
        s.add_argument("--law", choices=LAWS, default="controller_step")
    h = sub.add_parser("header", parents=[common])
    h.add_argument("out")
    r = sub.add_parser("report", parents=[common])
    r.add_argument("--elf", type=Path, required=True)
    r.add_argument("--su", type=Path, action="append", required=True)
    r.add_argument("--tick", action="append", required=True)
    r.add_argument("--qemu-log", type=Path)
    r.add_argument("--prefix", default="arm-none-eabi-")
    r.add_argument("--mhz", type=float, default=168.0)
    r.add_argument("--cpi", type=float, default=2.0)
    r.add_argument("--json", type=Path)
    fg = sub.add_parser("figures", parents=[common])
    fg.add_argument("--json", type=Path, action="append", required=True)
    fg.add_argument("--out", type=Path, required=True)
    fg.add_argument("--mhz", type=float, default=168.0)
    fg.add_argument("--cpi", type=float, default=2.0)
    args = ap.parse_args(argv)
    if args.cmd == "figures":
        figures(args.json, args.out, args.mhz, args.cpi, args.robot)
        return 0
    if args.cmd == "scenario":
        robot, params, result = simulate(args.duration, not args.no_fault, args.law, args.robot)
        write_scenario(Path(args.out), robot, params, result, law=args.law)
    elif args.cmd == "compare":
        _, _, result = simulate(args.duration, not args.no_fault, args.law, args.robot)
        diff = compare(result, Path(args.csv), args.law)
        print("host build vs ftc_core.simulate, largest |difference|: " +
              ", ".join(f"{k} {v:.3g}" for k, v in diff.items()))
        return 0 if max(diff.values()) <= 1e-12 else 1
    elif args.cmd == "header":
        params_header(Path(args.out), args.robot)
    else:
        report(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
