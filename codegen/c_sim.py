"""C loops for simulation hosts (written to <robot>_sim.c): firmware does not need them.

- <r>_plant_rollout: N plant periods under a torque sequence, one call.
- <r>_closed_loop:   N servo ticks of sensor model -> controller_step -> actuator faults ->
                     plant_step, one call (the numbers ftc_core.simulate reports).
                     Both loops take the plant with model error (uncertain_plant_step) when
                     io->plant_scale is set, and the ftc loop can continue a run from any
                     tick (x0, s0 and y0, the readings a stuck encoder repeats).
- <r>_normal_fill:   Gaussian noise from a seed (the PRNG below), so a seed means the same
                     noise on every host, whatever its numpy or libm.
- <f>_batch:         any function at k points, one call.

The noise generator (NOISE_DOC) is xoshiro256** seeded through splitmix64; each deviate is
an Irwin-Hall sum of twelve 16-bit uniforms, centred and scaled to unit variance.  It uses
integer operations, exact additions and one multiplication: the same bits on every IEEE-754
host.  ftc_core.noise holds a pure-Python copy that the tests compare against.
"""
from __future__ import annotations

import casadi as ca

CLOSED_LOOP_FIELDS = [  # (C type, name, meaning): the io struct, in order
    ("casadi_int", "steps", "servo ticks to simulate"),
    ("casadi_real", "dt", "servo period, s"),
    ("casadi_real", "friction", "plant friction on (1) or off (0)"),
    ("casadi_real", "q_quantum", "encoder resolution, rad (0: no quantisation)"),
    ("const casadi_real*", "x0", "plant state [q, qd, z] at t = 0"),
    ("const casadi_real*", "xc0", "controller state at t = 0"),
    ("const casadi_real*", "p", "controller parameters"),
    ("const casadi_real*", "ref", "steps x [q_d, qd_d, qdd_d]"),
    ("const casadi_real*", "f_add", "steps x NQ additive actuator-fault torque, N m"),
    ("const casadi_real*", "loe", "steps x NQ loss of effectiveness rho"),
    ("const casadi_real*", "q_noise", "steps x NQ position-sensor noise, rad"),
    ("const casadi_real*", "v_noise", "steps x NQ velocity-measurement noise, rad/s"),
    ("const casadi_real*", "plant_scale", "3NQ the plant's [mass, inertia, friction] factors over the "
     "model's (uncertain_plant_step); NULL: plant_step, the model itself"),
    ("casadi_real*", "x", "out: steps x NX plant state after each tick"),
    ("casadi_real*", "xc", "out: steps x NC controller state after each tick"),
    ("casadi_real*", "tau", "out: steps x NQ commanded torque"),
    ("casadi_real*", "diag", "out: steps x ND controller diagnostics"),
]


FTC_LOOP_FIELDS = [
    ("casadi_int", "steps", "servo ticks to simulate"),
    ("casadi_real", "dt", "servo period, s"),
    ("casadi_real", "friction", "plant friction on (1) or off (0)"),
    ("casadi_real", "q_quantum", "encoder resolution, rad (0: no quantisation)"),
    ("const casadi_real*", "x0", "plant state [q, qd, z] at t = 0"),
    ("const casadi_real*", "s0", "tick state at t = 0"),
    ("const casadi_real*", "p", "tick parameters"),
    ("const casadi_real*", "ref", "steps x [q_d, qd_d, qdd_d]"),
    ("const casadi_real*", "f_add", "steps x NQ additive actuator-fault torque, N m"),
    ("const casadi_real*", "loe", "steps x NQ loss of effectiveness rho"),
    ("const casadi_real*", "noise", "steps x 2NQ encoder noise [primary, backup], rad"),
    ("const casadi_real*", "gain", "steps x 2NQ encoder gain (1: healthy)"),
    ("const casadi_real*", "offset", "steps x 2NQ encoder offset, rad"),
    ("const casadi_real*", "stuck", "steps x 2NQ 1: the encoder repeats its last reading"),
    ("const casadi_real*", "invalid", "steps x 2NQ 1: the encoder reads NaN"),
    ("const casadi_real*", "y0", "2NQ readings before tick 0, repeated by an encoder stuck from tick 0; "
     "NULL: the true angle"),
    ("const casadi_real*", "plant_scale", "3NQ the plant's [mass, inertia, friction] factors over the "
     "model's (uncertain_plant_step); NULL: plant_step, the model itself"),
    ("casadi_real*", "x", "out: steps x NX plant state after each tick"),
    ("casadi_real*", "s", "out: steps x NS tick state after each tick"),
    ("casadi_real*", "y", "out: steps x 2NQ encoder readings fed to the tick"),
    ("casadi_real*", "tau", "out: steps x NQ commanded torque"),
    ("casadi_real*", "diag", "out: steps x NDT tick diagnostics"),
]


NOISE_DOC = (
    "Gaussian noise: out[r * cols + c] = std[c] * z, z drawn row by row from xoshiro256** "
    "(Blackman & Vigna 2018), whose state is four splitmix64 outputs starting from "
    "splitmix64(seed) ^ stream.  z = (sum of the twelve 16-bit lanes of three 64-bit outputs "
    "- 393210) / sqrt(2^32 - 1): zero mean, unit variance, |z| < 6 (Irwin-Hall).")
# 1 / sqrt(var of a sum of twelve uniform 16-bit lanes) = 1 / sqrt(65536^2 - 1)
NOISE_SCALE = repr(1.0 / (65536.0**2 - 1.0) ** 0.5)

LOOP_LAYOUTS = {"closed_loop": CLOSED_LOOP_FIELDS, "ftc_loop": FTC_LOOP_FIELDS}


def loop_layouts() -> dict:
    """The io structs for the manifest, so the runtime builds its ctypes structs from them."""
    return {name: [{"ctype": ctype, "name": field, "doc": doc} for ctype, field, doc in fields]
            for name, fields in LOOP_LAYOUTS.items()}


def _noise(prefix: str) -> list[str]:
    return [
        f"/* {NOISE_DOC} */",
        "typedef char ftc_ull_is_64_bits[sizeof(unsigned long long) == 8 ? 1 : -1];",
        "static unsigned long long ftc_splitmix64(unsigned long long* x) {",
        "  unsigned long long z = (*x += 0x9E3779B97F4A7C15ULL);",
        "  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;",
        "  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;",
        "  return z ^ (z >> 31);",
        "}",
        "static unsigned long long ftc_rotl(unsigned long long x, int k) { return (x << k) | (x >> (64 - k)); }",
        "static unsigned long long ftc_xoshiro256ss(unsigned long long* s) {",
        "  unsigned long long result = ftc_rotl(s[1] * 5, 7) * 9, t = s[1] << 17;",
        "  s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3];",
        "  s[2] ^= t; s[3] = ftc_rotl(s[3], 45);",
        "  return result;",
        "}",
        f"int {prefix}_normal_fill(unsigned long long seed, unsigned long long stream, casadi_int rows,",
        "    casadi_int cols, const casadi_real* std, casadi_real* out) {",
        "  unsigned long long s[4], x = seed, sum, u;",
        "  casadi_int r, c, k, lane;",
        "  x = ftc_splitmix64(&x) ^ stream;",
        "  for (k = 0; k < 4; ++k) s[k] = ftc_splitmix64(&x);",
        "  for (r = 0; r < rows; ++r)",
        "    for (c = 0; c < cols; ++c) {",
        "      sum = 0;",
        "      for (k = 0; k < 3; ++k)",
        "        for (u = ftc_xoshiro256ss(s), lane = 0; lane < 4; ++lane, u >>= 16) sum += u & 0xFFFFULL;",
        f"      out[r * cols + c] = std[c] * (((casadi_real)sum - 393210.0) * {NOISE_SCALE});",
        "    }",
        "  return 0;",
        "}", ""]


def _struct(prefix: str, name: str, fields) -> list[str]:
    return ["typedef struct {"] + [f"  {ctype} {f};  /* {doc} */" for ctype, f, doc in fields] + \
        [f"}} {prefix}_{name}_io;", f"int {prefix}_{name}(const {prefix}_{name}_io* io, casadi_int* iw, casadi_real* w);"]


def prototypes(prefix: str, functions: list[ca.Function]) -> list[str]:
    lines = [f"int {prefix}_normal_fill(unsigned long long seed, unsigned long long stream, casadi_int rows,",
             "    casadi_int cols, const casadi_real* std, casadi_real* out);",
             f"int {prefix}_plant_rollout(const casadi_real* x0, const casadi_real* tau, casadi_int steps,",
             "    casadi_real dt, casadi_real friction, casadi_real* x_traj, casadi_int* iw, casadi_real* w);"]
    names = {f.name() for f in functions}
    if f"{prefix}_controller_step" in names:
        lines += _struct(prefix, "closed_loop", CLOSED_LOOP_FIELDS)
    if f"{prefix}_ftc_tick" in names:
        lines += _struct(prefix, "ftc_loop", FTC_LOOP_FIELDS)
    lines += [f"int {f.name()}_batch(casadi_int count, const casadi_real** arg, casadi_real** res, "
              "casadi_int* iw, casadi_real* w);" for f in functions]
    return lines


def _rollout(prefix: str) -> list[str]:
    up = prefix.upper()
    return [
        "/* steps plant periods with torques tau[k*NQ..]; x_traj[k*NX..] is the state after",
        "   period k. iw, w: work of at least the plant_step sizes. Returns 0 on success. */",
        f"int {prefix}_plant_rollout(const casadi_real* x0, const casadi_real* tau, casadi_int steps,",
        "    casadi_real dt, casadi_real friction, casadi_real* x_traj, casadi_int* iw, casadi_real* w) {",
        f"  const casadi_real* arg[{prefix}_plant_step_SZ_ARG];",
        f"  casadi_real* res[{prefix}_plant_step_SZ_RES];",
        "  casadi_int k;",
        "  for (k = 0; k < steps; ++k) {",
        f"    arg[0] = k ? x_traj + (k - 1) * {up}_NX : x0;",
        f"    arg[1] = tau + k * {up}_NQ;",
        "    arg[2] = &dt;",
        "    arg[3] = &friction;",
        f"    res[0] = x_traj + k * {up}_NX;",
        f"    if ({prefix}_plant_step(arg, res, iw, w, 0)) return 1;",
        "  }",
        "  return 0;",
        "}", ""]


def _plant_buffers(prefix: str, uncertain: bool) -> list[str]:
    """The plant call's argument arrays, wide enough for uncertain_plant_step where it exists."""
    size = f"{prefix}_uncertain_plant_step_SZ_ARG" if uncertain else f"{prefix}_plant_step_SZ_ARG + 1"
    step = f"{prefix}_uncertain_plant_step" if uncertain else f"{prefix}_plant_step"
    return [f"  const casadi_real* parg[{size}];   /* also holds plant_step's, and plant_scale */",
            f"  casadi_real* pres[{step}_SZ_RES];"]


def _fault_and_plant(prefix: str, law_res: str, uncertain: bool) -> list[str]:
    """End of a loop tick: actuator faults on the commanded torque, then the plant period
    (without an uncertain_plant_step, as for recursive dynamics, plant_scale is refused: 2)."""
    up, plant = prefix.upper(), f"{prefix}_plant_step"
    call = (f"io->plant_scale ? {prefix}_uncertain_plant_step(parg, pres, iw, w, 0) : {plant}(parg, pres, iw, w, 0)"
            if uncertain else f"{plant}(parg, pres, iw, w, 0)")
    return (["    if (io->plant_scale) return 2;"] if not uncertain else []) + [
        f"    for (i = 0; i < {up}_NQ; ++i)",
        f"      applied[i] = (1 - io->loe[k * {up}_NQ + i]) * {law_res}[0][i] + io->f_add[k * {up}_NQ + i];",
        "    parg[0] = x; parg[1] = applied; parg[2] = &io->dt; parg[3] = &io->friction; parg[4] = io->plant_scale;",
        f"    pres[0] = io->x + k * {up}_NX;",
        f"    if ({call}) return 1;",
        "  }",
        "  return 0;",
        "}", ""]


def _closed_loop(prefix: str, uncertain: bool) -> list[str]:
    up, ctrl = prefix.upper(), f"{prefix}_controller_step"
    return [
        "/* io->steps servo ticks: measure (noise, quantisation), control, fault, plant. */",
        f"int {prefix}_closed_loop(const {prefix}_closed_loop_io* io, casadi_int* iw, casadi_real* w) {{",
        f"  const casadi_real* carg[{ctrl}_SZ_ARG];",
        f"  casadi_real* cres[{ctrl}_SZ_RES];",
    ] + _plant_buffers(prefix, uncertain) + [
        f"  casadi_real q_meas[{up}_NQ], v_meas[{up}_NQ], applied[{up}_NQ];",
        "  casadi_int k, i;",
        "  for (k = 0; k < io->steps; ++k) {",
        f"    const casadi_real* x = k ? io->x + (k - 1) * {up}_NX : io->x0;",
        f"    const casadi_real* xc = k ? io->xc + (k - 1) * {up}_NC : io->xc0;",
        f"    for (i = 0; i < {up}_NQ; ++i) {{",
        f"      casadi_real reading = x[i] + io->q_noise[k * {up}_NQ + i];",
        "      q_meas[i] = io->q_quantum > 0 ? io->q_quantum * floor(reading / io->q_quantum + 0.5) : reading;",
        f"      v_meas[i] = x[{up}_NQ + i] + io->v_noise[k * {up}_NQ + i];",
        "    }",
        f"    carg[0] = q_meas; carg[1] = v_meas; carg[2] = io->ref + k * 3 * {up}_NQ;",
        "    carg[3] = xc; carg[4] = io->p; carg[5] = &io->dt;",
        f"    cres[0] = io->tau + k * {up}_NQ; cres[1] = io->xc + k * {up}_NC;",
        f"    cres[2] = io->diag + k * {up}_ND;",
        f"    if ({ctrl}(carg, cres, iw, w, 0)) return 1;",
    ] + _fault_and_plant(prefix, "cres", uncertain)


def _ftc_loop(prefix: str, uncertain: bool) -> list[str]:
    up, tick = prefix.upper(), f"{prefix}_ftc_tick"
    return [
        "/* io->steps servo ticks with two encoders per joint: sensor model (noise, gain, offset,",
        "   stuck, NaN, quantisation), ftc_tick, actuator faults, plant. */",
        f"int {prefix}_ftc_loop(const {prefix}_ftc_loop_io* io, casadi_int* iw, casadi_real* w) {{",
        f"  const casadi_real* targ[{tick}_SZ_ARG];",
        f"  casadi_real* tres[{tick}_SZ_RES];",
    ] + _plant_buffers(prefix, uncertain) + [
        f"  casadi_real applied[{up}_NQ];",
        "  casadi_int k, i;",
        "  for (k = 0; k < io->steps; ++k) {",
        f"    const casadi_real* x = k ? io->x + (k - 1) * {up}_NX : io->x0;",
        f"    const casadi_real* s = k ? io->s + (k - 1) * {up}_NS : io->s0;",
        f"    casadi_real* y = io->y + k * 2 * {up}_NQ;",
        f"    for (i = 0; i < 2 * {up}_NQ; ++i) {{",
        f"      casadi_int at = k * 2 * {up}_NQ + i;",
        f"      casadi_real reading = io->gain[at] * (x[i % {up}_NQ] + io->noise[at]) + io->offset[at];",
        "      if (io->q_quantum > 0) reading = io->q_quantum * floor(reading / io->q_quantum + 0.5);",
        f"      if (io->stuck[at] > 0.5) reading = k ? y[i - 2 * {up}_NQ] : io->y0 ? io->y0[i] : x[i % {up}_NQ];",
        "      y[i] = io->invalid[at] > 0.5 ? NAN : reading;",
        "    }",
        f"    targ[0] = y; targ[1] = io->ref + k * 3 * {up}_NQ; targ[2] = s; targ[3] = io->p;",
        "    targ[4] = &io->dt;",
        f"    tres[0] = io->tau + k * {up}_NQ; tres[1] = io->s + k * {up}_NS;",
        f"    tres[2] = io->diag + k * {up}_NDT;",
        f"    if ({tick}(targ, tres, iw, w, 0)) return 1;",
    ] + _fault_and_plant(prefix, "tres", uncertain)


def _batch(f: ca.Function) -> list[str]:
    name = f.name()
    lines = [f"/* {name} at count points: input i and output j hold count consecutive blocks. */",
             f"int {name}_batch(casadi_int count, const casadi_real** arg, casadi_real** res,",
             "    casadi_int* iw, casadi_real* w) {",
             f"  const casadi_real* a[{name}_SZ_ARG];",
             f"  casadi_real* r[{name}_SZ_RES];",
             "  casadi_int k, i;",
             f"  for (i = 0; i < {name}_SZ_ARG; ++i) a[i] = 0;",
             f"  for (i = 0; i < {name}_SZ_RES; ++i) r[i] = 0;",
             "  for (k = 0; k < count; ++k) {"]
    lines += [f"    a[{i}] = arg[{i}] + k * {f.nnz_in(i)};" for i in range(f.n_in())]
    lines += [f"    r[{j}] = res[{j}] + k * {f.nnz_out(j)};" for j in range(f.n_out())]
    lines += [f"    if ({name}(a, r, iw, w, 0)) return 1;", "  }", "  return 0;", "}", ""]
    return lines


def source(prefix: str, functions: list[ca.Function]) -> str:
    lines = ["#include <math.h>", f'#include "{prefix}.h"', ""] + _noise(prefix) + _rollout(prefix)
    names = {f.name() for f in functions}
    uncertain = f"{prefix}_uncertain_plant_step" in names
    if f"{prefix}_controller_step" in names:
        lines += _closed_loop(prefix, uncertain)
    if f"{prefix}_ftc_tick" in names:
        lines += _ftc_loop(prefix, uncertain)
    for f in functions:
        lines += _batch(f)
    return "\n".join(lines)
