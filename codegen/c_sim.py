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

Both servo loops can draw their own inputs, so that a simulation is one C call with nothing
prepared per tick in Python: with io->ref_spec set they evaluate the joint references
(REFERENCE_KINDS, the classes of ftc_core.trajectory, with numpy's operations in numpy's
order) into io->ref, and with a noise standard deviation set they draw the noise from
io->noise_seed into the noise array, tick by tick, the same numbers as <r>_normal_fill.
Left NULL, they read those arrays as given (a campaign's variants share them).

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
    ("casadi_real*", "ref", "steps x [q_d, qd_d, qdd_d]: read; written (steps + 1 rows) from ref_spec"),
    ("const casadi_real*", "ref_spec", "the joint references, one record per joint (REFERENCE_DOC); "
     "NULL: ref is read"),
    ("const casadi_real*", "f_add", "steps x NQ additive actuator-fault torque, N m"),
    ("const casadi_real*", "loe", "steps x NQ loss of effectiveness rho"),
    ("casadi_real*", "q_noise", "steps x NQ position-sensor noise, rad: read; drawn when q_noise_std is set"),
    ("casadi_real*", "v_noise", "steps x NQ velocity-measurement noise, rad/s: read; drawn when v_noise_std "
     "is set"),
    ("unsigned long long", "noise_seed", "the seed of drawn noise (q_noise stream 0, v_noise stream 1)"),
    ("const casadi_real*", "q_noise_std", "NQ position-noise standard deviations, rad; NULL: q_noise is read"),
    ("const casadi_real*", "v_noise_std", "NQ velocity-noise standard deviations, rad/s; NULL: v_noise is read"),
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
    ("casadi_real*", "ref", "steps x [q_d, qd_d, qdd_d]: read; written (steps + 1 rows) from ref_spec"),
    ("const casadi_real*", "ref_spec", "the joint references, one record per joint (REFERENCE_DOC); "
     "NULL: ref is read"),
    ("const casadi_real*", "f_add", "steps x NQ additive actuator-fault torque, N m"),
    ("const casadi_real*", "loe", "steps x NQ loss of effectiveness rho"),
    ("casadi_real*", "noise", "steps x 2NQ encoder noise [primary, backup], rad: read; drawn when noise_std "
     "is set"),
    ("unsigned long long", "noise_seed", "the seed of drawn noise (stream 2)"),
    ("const casadi_real*", "noise_std", "2NQ encoder-noise standard deviations, rad; NULL: noise is read"),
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


# The references the loops evaluate (ftc_core.trajectory's classes): a record per joint,
# [code, fields...], joints one after the other; Waypoints' fields are its point count m, then
# m times, then m positions.  omega = 2 pi frequency, as ftc_core.trajectory.Sinusoid forms it.
REFERENCE_KINDS = [("Hold", ["value"]), ("SmoothMove", ["start", "target", "t0", "duration"]),
                   ("Sinusoid", ["offset", "amplitude", "omega", "phase", "ramp"]),
                   ("Waypoints", ["count", "times", "positions"])]
REFERENCE_DOC = ("a record per joint, [code, fields...]: " + "; ".join(
    f"{code} {name} [{', '.join(fields)}]" for code, (name, fields) in enumerate(REFERENCE_KINDS)) +
    " (Waypoints: count m, then m times, then m positions)")
# The loops' noise streams (ftc_core.noise names them; a test checks they agree).
NOISE_STREAMS = {"position": 0, "velocity": 1, "encoders": 2}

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


def reference_layout() -> dict:
    """The loops' reference records for the manifest (ftc_core.simulate writes them)."""
    return {"doc": REFERENCE_DOC,
            "kinds": [{"name": name, "code": code, "fields": fields}
                      for code, (name, fields) in enumerate(REFERENCE_KINDS)]}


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
        "static void ftc_noise_start(unsigned long long seed, unsigned long long stream, unsigned long long* s) {",
        "  unsigned long long x = seed;",
        "  int k;",
        "  x = ftc_splitmix64(&x) ^ stream;",
        "  for (k = 0; k < 4; ++k) s[k] = ftc_splitmix64(&x);",
        "}",
        "static casadi_real ftc_normal(unsigned long long* s) {",
        "  unsigned long long sum = 0, u;",
        "  int k, lane;",
        "  for (k = 0; k < 3; ++k)",
        "    for (u = ftc_xoshiro256ss(s), lane = 0; lane < 4; ++lane, u >>= 16) sum += u & 0xFFFFULL;",
        f"  return ((casadi_real)sum - 393210.0) * {NOISE_SCALE};",
        "}",
        "/* one row of noise: out[c] = std[c] * z */",
        "static void ftc_noise_row(unsigned long long* s, casadi_int cols, const casadi_real* std, casadi_real* out) {",
        "  casadi_int c;",
        "  for (c = 0; c < cols; ++c) out[c] = std[c] * ftc_normal(s);",
        "}",
        f"int {prefix}_normal_fill(unsigned long long seed, unsigned long long stream, casadi_int rows,",
        "    casadi_int cols, const casadi_real* std, casadi_real* out) {",
        "  unsigned long long s[4];",
        "  casadi_int r;",
        "  ftc_noise_start(seed, stream, s);",
        "  for (r = 0; r < rows; ++r) ftc_noise_row(s, cols, std, out + r * cols);",
        "  return 0;",
        "}", ""]


WAYPOINTS = next(code for code, (name, _) in enumerate(REFERENCE_KINDS) if name == "Waypoints")


def _record_sizes() -> str:
    """The C expression of a record's length in doubles, for `code` at `records`."""
    text = "0"
    for code, (name, fields) in reversed(list(enumerate(REFERENCE_KINDS))):
        size = "2 + 2 * (casadi_int)records[1]" if code == WAYPOINTS else str(1 + len(fields))
        text = f"code == {code} ? {size} : {text}"
    return text


def _references(prefix: str) -> list[str]:
    """The reference records' evaluation: ftc_core.trajectory's formulas, each operation in the
    order numpy does it (powers are products, sin and cos libm's), so that the loop's reference
    equals trajectory.reference's."""
    up = prefix.upper()
    return [
        f"/* References: {REFERENCE_DOC}. */",
        "static void ftc_blend(casadi_real u, casadi_real* s, casadi_real* ds, casadi_real* dds) {",
        "  u = u < 0.0 ? 0.0 : u > 1.0 ? 1.0 : u;",
        "  *s = u * u * u * (10.0 + u * (-15.0 + 6.0 * u));",
        "  *ds = 30.0 * (u * u) * ((1.0 - u) * (1.0 - u));",
        "  *dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u);",
        "}",
        "static void ftc_quintic(casadi_real t, casadi_real t0, casadi_real duration, casadi_real start,",
        "    casadi_real end, casadi_real* q, casadi_real* qd, casadi_real* qdd) {",
        "  casadi_real s, ds, dds, delta = end - start;",
        "  ftc_blend((t - t0) / duration, &s, &ds, &dds);",
        "  *q = (1.0 - s) * start + s * end;",
        "  *qd = delta * ds / duration;",
        "  *qdd = delta * dds / (duration * duration);",
        "}",
        "/* spec[j]: joint j's record; seg[j]: its current waypoint segment (t only grows). */",
        "static int ftc_reference(const casadi_real* const* spec, casadi_int* seg, casadi_real t, casadi_real* ref) {",
        "  casadi_int j;",
        f"  for (j = 0; j < {up}_NQ; ++j) {{",
        f"    const casadi_real* r = spec[j] + 1;",
        f"    casadi_real* q = ref + j, * qd = ref + {up}_NQ + j, * qdd = ref + 2 * {up}_NQ + j;",
        "    switch ((int)spec[j][0]) {",
        "      case 0: *q = r[0]; *qd = 0.0; *qdd = 0.0; break;                /* Hold */",
        "      case 1: ftc_quintic(t, r[2], r[3], r[0], r[1], q, qd, qdd); break;  /* SmoothMove */",
        "      case 2: {                                                          /* Sinusoid */",
        "        casadi_real a = r[1], w = r[2], ramp = r[4], angle = w * t + r[3], sn = sin(angle), cs = cos(angle);",
        "        casadi_real b = 1.0, db = 0.0, ddb = 0.0;",
        "        if (ramp > 0 && t >= ramp) {",
        "          *q = r[0] + a * sn; *qd = a * (w * cs); *qdd = a * -(w * w * sn);",
        "          break;",
        "        }",
        "        if (ramp > 0) {",
        "          ftc_blend(t / ramp, &b, &db, &ddb);",
        "          db = db / ramp; ddb = ddb / (ramp * ramp);",
        "        }",
        "        *q = r[0] + a * b * sn;",
        "        *qd = a * (db * sn + b * w * cs);",
        "        *qdd = a * (ddb * sn + 2.0 * db * w * cs - b * (w * w) * sn);",
        "        break;",
        "      }",
        "      case 3: {                                                          /* Waypoints */",
        "        casadi_int m = (casadi_int)r[0];",
        "        const casadi_real* times = r + 1, * positions = r + 1 + m;",
        "        while (seg[j] + 1 < m - 1 && times[seg[j] + 1] <= t) ++seg[j];",
        "        ftc_quintic(t, times[seg[j]], times[seg[j] + 1] - times[seg[j]], positions[seg[j]],",
        "                    positions[seg[j] + 1], q, qd, qdd);",
        "        break;",
        "      }",
        "      default: return 1;",
        "    }",
        "  }",
        "  return 0;",
        "}",
        "/* spec[j] for the records at `records`; 1 if one is malformed. */",
        "static int ftc_reference_records(const casadi_real* records, const casadi_real** spec, casadi_int* seg) {",
        "  casadi_int j;",
        f"  for (j = 0; j < {up}_NQ; ++j) {{",
        "    int code = (int)records[0];",
        "    spec[j] = records;",
        "    seg[j] = 0;",
        f"    if (code < 0 || code > {len(REFERENCE_KINDS) - 1} || (code == {WAYPOINTS} && records[1] < 2)) return 1;",
        f"    records += {_record_sizes()};",
        "  }",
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
    (without an uncertain_plant_step, as for recursive dynamics, plant_scale is refused: 2);
    after the last tick, the reference's last row (t = steps dt) when the loop evaluates it."""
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
        f"  if (io->ref_spec) ftc_reference(spec, seg, (casadi_real)io->steps * io->dt, io->ref + io->steps * 3 * {up}_NQ);",
        "  return 0;",
        "}", ""]


def _drawn_inputs(prefix: str, noises: list[tuple[str, str, str, str]]) -> tuple[list[str], list[str]]:
    """(declarations and set-up, start of each tick) for the inputs a loop draws itself: the
    reference from io->ref_spec (error 3: a malformed record) and each (noise field, its std
    field, its stream's name, its columns) from io->noise_seed."""
    up = prefix.upper()
    setup = [f"  const casadi_real* spec[{up}_NQ];",
             f"  casadi_int seg[{up}_NQ];",
             "  unsigned long long " + ", ".join(f"{name}_state[4]" for name, _, _, _ in noises) + ";",
             "  if (io->ref_spec && ftc_reference_records(io->ref_spec, spec, seg)) return 3;"]
    setup += [f"  if (io->{std}) ftc_noise_start(io->noise_seed, {NOISE_STREAMS[stream]}, {name}_state);"
              for name, std, stream, _ in noises]
    tick = [f"    if (io->ref_spec) ftc_reference(spec, seg, (casadi_real)k * io->dt, io->ref + k * 3 * {up}_NQ);"]
    tick += [f"    if (io->{std}) ftc_noise_row({name}_state, {cols}, io->{std}, io->{name} + k * {cols});"
             for name, std, _, cols in noises]
    return setup, tick


# The encoder model of both loops (the example firmware's host plant, examples/firmware/host/
# sim_plant.c, has its own copy, held to this one by its SIL test against ftc_core.simulate).
ENCODER = [
    "/* An encoder's reading of an angle: the nearest multiple of quantum (0: not quantised). */",
    "static casadi_real ftc_encoder(casadi_real angle, casadi_real quantum) {",
    "  return quantum > 0 ? quantum * floor(angle / quantum + 0.5) : angle;",
    "}",
    "",
]


def _closed_loop(prefix: str, uncertain: bool) -> list[str]:
    up, ctrl = prefix.upper(), f"{prefix}_controller_step"
    setup, tick = _drawn_inputs(prefix, [("q_noise", "q_noise_std", "position", f"{up}_NQ"),
                                         ("v_noise", "v_noise_std", "velocity", f"{up}_NQ")])
    return [
        "/* io->steps servo ticks: measure (noise, quantisation), control, fault, plant. */",
        f"int {prefix}_closed_loop(const {prefix}_closed_loop_io* io, casadi_int* iw, casadi_real* w) {{",
        f"  const casadi_real* carg[{ctrl}_SZ_ARG];",
        f"  casadi_real* cres[{ctrl}_SZ_RES];",
    ] + _plant_buffers(prefix, uncertain) + [
        f"  casadi_real q_meas[{up}_NQ], v_meas[{up}_NQ], applied[{up}_NQ];",
        "  casadi_int k, i;",
    ] + setup + [
        "  for (k = 0; k < io->steps; ++k) {",
    ] + tick + [
        f"    const casadi_real* x = k ? io->x + (k - 1) * {up}_NX : io->x0;",
        f"    const casadi_real* xc = k ? io->xc + (k - 1) * {up}_NC : io->xc0;",
        f"    for (i = 0; i < {up}_NQ; ++i) {{",
        f"      casadi_real reading = x[i] + io->q_noise[k * {up}_NQ + i];",
        "      q_meas[i] = ftc_encoder(reading, io->q_quantum);",
        f"      v_meas[i] = x[{up}_NQ + i] + io->v_noise[k * {up}_NQ + i];",
        "    }",
        f"    carg[0] = q_meas; carg[1] = v_meas; carg[2] = io->ref + k * 3 * {up}_NQ;",
        "    carg[3] = xc; carg[4] = io->p; carg[5] = &io->dt;",
        f"    cres[0] = io->tau + k * {up}_NQ; cres[1] = io->xc + k * {up}_NC;",
        f"    cres[2] = io->diag + k * {up}_ND;",
        f"    if ({ctrl}(carg, cres, iw, w, 0)) return 1;",
    ] + _fault_and_plant(prefix, "cres", uncertain)


def _ftc_loop(prefix: str, uncertain: bool) -> list[str]:
    up, tick_fn = prefix.upper(), f"{prefix}_ftc_tick"
    setup, tick = _drawn_inputs(prefix, [("noise", "noise_std", "encoders", f"2 * {up}_NQ")])
    return [
        "/* io->steps servo ticks with two encoders per joint: sensor model (noise, gain, offset,",
        "   stuck, NaN, quantisation), ftc_tick, actuator faults, plant. */",
        f"int {prefix}_ftc_loop(const {prefix}_ftc_loop_io* io, casadi_int* iw, casadi_real* w) {{",
        f"  const casadi_real* targ[{tick_fn}_SZ_ARG];",
        f"  casadi_real* tres[{tick_fn}_SZ_RES];",
    ] + _plant_buffers(prefix, uncertain) + [
        f"  casadi_real applied[{up}_NQ];",
        "  casadi_int k, i;",
    ] + setup + [
        "  for (k = 0; k < io->steps; ++k) {",
    ] + tick + [
        f"    const casadi_real* x = k ? io->x + (k - 1) * {up}_NX : io->x0;",
        f"    const casadi_real* s = k ? io->s + (k - 1) * {up}_NS : io->s0;",
        f"    casadi_real* y = io->y + k * 2 * {up}_NQ;",
        f"    for (i = 0; i < 2 * {up}_NQ; ++i) {{",
        f"      casadi_int at = k * 2 * {up}_NQ + i;",
        f"      casadi_real reading = io->gain[at] * (x[i % {up}_NQ] + io->noise[at]) + io->offset[at];",
        "      reading = ftc_encoder(reading, io->q_quantum);",
        f"      if (io->stuck[at] > 0.5) reading = k ? y[i - 2 * {up}_NQ] : io->y0 ? io->y0[i] : x[i % {up}_NQ];",
        "      y[i] = io->invalid[at] > 0.5 ? NAN : reading;",
        "    }",
        f"    targ[0] = y; targ[1] = io->ref + k * 3 * {up}_NQ; targ[2] = s; targ[3] = io->p;",
        "    targ[4] = &io->dt;",
        f"    tres[0] = io->tau + k * {up}_NQ; tres[1] = io->s + k * {up}_NS;",
        f"    tres[2] = io->diag + k * {up}_NDT;",
        f"    if ({tick_fn}(targ, tres, iw, w, 0)) return 1;",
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
    if {f"{prefix}_controller_step", f"{prefix}_ftc_tick"} & names:
        lines += _references(prefix) + ENCODER
    if f"{prefix}_controller_step" in names:
        lines += _closed_loop(prefix, uncertain)
    if f"{prefix}_ftc_tick" in names:
        lines += _ftc_loop(prefix, uncertain)
    for f in functions:
        lines += _batch(f)
    return "\n".join(lines)
