/* Callgrind drivers for the generated C.  Instructions per call = (Ir(reps) - Ir(0)) / reps,
 * so start-up, reading the input file and set-up cancel.
 *
 * One function (default):
 *   cc -O2 -DFN=<robot>_forward_dynamics -DHEADER='"<robot>.h"' -I generated/<robot> ...
 *   driver REPS [INPUTS]   calls FN REPS times.
 *   INPUTS: a file of native doubles holding P >= 1 records; a record is one value of every
 *   input in order (input 0's values, then input 1's, ..., sizes from FN_sparsity_in).  Call
 *   k uses record k % P.  bench/run.py writes records taken from ticks of a closed-loop
 *   simulation.  Without INPUTS: one record of arbitrary values spanning 0.05 .. 2.25
 *   (near-zero angles would take libm's cheapest sin/cos path and undercount by ~5%).
 *   Either way call k adds 1e-7 to one of the first entries of input 0 (the state, or for
 *   ftc_tick the primary encoder readings), so nothing is hoisted out of the loop.
 *
 * The closed loop (-DCLOSED_LOOP -DROBOT=<robot>, compiled with <robot>.c and <robot>_sim.c):
 *   driver TICKS CASE      runs <robot>_closed_loop for TICKS ticks of the case file, doubles
 *   [steps, nq, nx, nc, nd, np, dt, friction, q_quantum], x0 (nx), xc0 (nc), p (np),
 *   ref (steps x 3nq), f_add, loe, q_noise, v_noise (steps x nq each); TICKS <= steps.
 *
 * The full-FTC loop (-DFTC_LOOP -DROBOT=<robot>, compiled with <robot>.c and <robot>_sim.c):
 *   driver TICKS CASE      runs <robot>_ftc_loop (encoder model, <robot>_ftc_tick, actuator
 *   faults, <robot>_plant_step) for TICKS ticks of the case file, doubles
 *   [steps, nq, nx, ns, nd, np, dt, friction, q_quantum], x0 (nx), s0 (ns), p (np),
 *   ref (steps x 3nq), f_add, loe (steps x nq each), noise, gain, offset, stuck, invalid
 *   (steps x 2nq each); TICKS <= steps. */
#include <stdio.h>
#include <stdlib.h>
#include HEADER

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define BIGGER(a, b) ((a) > (b) ? (a) : (b))

static casadi_real* read_doubles(const char* path, long* count) {
  FILE* f = fopen(path, "rb");
  long bytes;
  casadi_real* data;
  if (!f) { perror(path); exit(2); }
  fseek(f, 0, SEEK_END);
  bytes = ftell(f);
  rewind(f);
  data = malloc(bytes > 0 ? bytes : 1);
  if (!data || bytes % sizeof(casadi_real) || fread(data, 1, bytes, f) != (size_t)bytes) {
    fprintf(stderr, "%s: not a whole number of doubles\n", path);
    exit(2);
  }
  fclose(f);
  *count = bytes / sizeof(casadi_real);
  return data;
}

/* Nonzeros of a CasADi sparsity pattern: {nrow, ncol, 1} when dense, else colind follows. */
static long nnz(const casadi_int* sp) { return sp[2] == 1 ? sp[0] * sp[1] : sp[2 + sp[1]]; }

static void require(int ok, const char* what) {
  if (!ok) { fprintf(stderr, "count_driver: %s\n", what); exit(2); }
}

#if !defined(CLOSED_LOOP) && !defined(FTC_LOOP)
#define SZ(what) CAT(FN, what)
#define MAX_OUT 256

int main(int argc, char** argv) {
  static casadi_real out[SZ(_SZ_RES)][MAX_OUT];
  static casadi_int iw[SZ(_SZ_IW) + 1];
  static casadi_real w[SZ(_SZ_W) + 1];
  casadi_real* res[SZ(_SZ_RES)];
  const casadi_real** args; /* P tables of SZ_ARG input pointers, one per record */
  long reps = argc > 1 ? atol(argv[1]) : 1000, k, count, record = 0, records, vary;
  long n_in = CAT(FN, _n_in)(), offset[SZ(_SZ_ARG) + 1], i, j;
  casadi_real* data;
  double sink = 0;
  for (i = 0; i < n_in; ++i) {
    offset[i] = record;
    record += nnz(CAT(FN, _sparsity_in)(i));
  }
  offset[n_in] = record;
  for (i = 0; i < CAT(FN, _n_out)(); ++i) {
    require(nnz(CAT(FN, _sparsity_out)(i)) <= MAX_OUT, "an output exceeds MAX_OUT");
    res[i] = out[i];
  }
  if (argc > 2) {
    data = read_doubles(argv[2], &count);
    require(count > 0 && count % record == 0, "input file is not a whole number of records");
  } else { /* the arbitrary record */
    count = record;
    data = malloc(record * sizeof(casadi_real));
    for (i = 0; i < n_in; ++i)
      for (j = offset[i]; j < offset[i + 1]; ++j)
        data[j] = 0.1 * ((i * 7 + (j - offset[i]) * 13) % 23) + 0.05;
    if (n_in > 2) data[offset[2]] = 0.001; /* a period, for step functions whose third input is dt */
    if (n_in > 3) data[offset[3]] = 1.0;
  }
  records = count / record;
  args = malloc(records * SZ(_SZ_ARG) * sizeof *args);
  for (k = 0; k < records; ++k)
    for (i = 0; i < SZ(_SZ_ARG); ++i) args[k * SZ(_SZ_ARG) + i] = i < n_in ? data + k * record + offset[i] : 0;
  vary = nnz(CAT(FN, _sparsity_in)(0)) < 5 ? nnz(CAT(FN, _sparsity_in)(0)) : 5;
  for (k = 0; k < reps; ++k) {
    long r = k % records;
    data[r * record + k % vary] += 1e-7; /* vary the state so nothing is hoisted out of the loop */
    FN(args + r * SZ(_SZ_ARG), res, iw, w, 0);
    sink += out[0][0];
  }
  return sink == 12345.678;
}

#elif defined(CLOSED_LOOP)
#define FN CAT(ROBOT, _closed_loop)
#define CTRL(what) CAT(CAT(ROBOT, _controller_step), what)
#define PLANT(what) CAT(CAT(ROBOT, _plant_step), what)

int main(int argc, char** argv) {
  static casadi_int iw[BIGGER(CTRL(_SZ_IW), PLANT(_SZ_IW)) + 1];
  static casadi_real w[BIGGER(CTRL(_SZ_W), PLANT(_SZ_W)) + 1];
  CAT(FN, _io) io = {0};   /* optional inputs (plant_scale, y0) NULL */
  long ticks = argc > 1 ? atol(argv[1]) : 0, count, steps, nq, nx, nc, nd, np;
  casadi_real* d;
  casadi_real* p;   /* the loops write ref and noise only when told to (ref_spec, *_std: NULL here) */
  int status;
  require(argc > 2, "usage: driver TICKS CASE");
  d = read_doubles(argv[2], &count);
  require(count >= 9, "case file too short");
  steps = (long)d[0]; nq = (long)d[1]; nx = (long)d[2]; nc = (long)d[3]; nd = (long)d[4]; np = (long)d[5];
  require(nq == nnz(CTRL(_sparsity_in)(0)) && nc == nnz(CTRL(_sparsity_in)(3)) &&
          np == nnz(CTRL(_sparsity_in)(4)) && nd == nnz(CTRL(_sparsity_out)(2)) &&
          nx == nnz(PLANT(_sparsity_in)(0)), "case sizes do not match the generated functions");
  require(count == 9 + nx + nc + np + steps * 3 * nq + 4 * steps * nq, "case file has the wrong length");
  require(0 <= ticks && ticks <= steps, "TICKS must be in 0 .. steps");
  io.steps = ticks; io.dt = d[6]; io.friction = d[7]; io.q_quantum = d[8];
  p = d + 9;
  io.x0 = p; p += nx;
  io.xc0 = p; p += nc;
  io.p = p; p += np;
  io.ref = p; p += steps * 3 * nq;
  io.f_add = p; p += steps * nq;
  io.loe = p; p += steps * nq;
  io.q_noise = p; p += steps * nq;
  io.v_noise = p;
  io.x = malloc((steps + 1) * nx * sizeof(casadi_real));
  io.xc = malloc((steps + 1) * nc * sizeof(casadi_real));
  io.tau = malloc((steps + 1) * nq * sizeof(casadi_real));
  io.diag = malloc((steps + 1) * nd * sizeof(casadi_real));
  status = FN(&io, iw, w);
  return status != 0 || io.x[0] == 12345.678;
}

#else /* FTC_LOOP */
#define FN CAT(ROBOT, _ftc_loop)
#define TICK(what) CAT(CAT(ROBOT, _ftc_tick), what)
#define PLANT(what) CAT(CAT(ROBOT, _plant_step), what)

int main(int argc, char** argv) {
  static casadi_int iw[BIGGER(TICK(_SZ_IW), PLANT(_SZ_IW)) + 1];
  static casadi_real w[BIGGER(TICK(_SZ_W), PLANT(_SZ_W)) + 1];
  CAT(FN, _io) io = {0};   /* optional inputs (plant_scale, y0) NULL */
  long ticks = argc > 1 ? atol(argv[1]) : 0, count, steps, nq, nx, ns, nd, np;
  casadi_real* d;
  casadi_real* p;   /* the loops write ref and noise only when told to (ref_spec, *_std: NULL here) */
  int status;
  require(argc > 2, "usage: driver TICKS CASE");
  d = read_doubles(argv[2], &count);
  require(count >= 9, "case file too short");
  steps = (long)d[0]; nq = (long)d[1]; nx = (long)d[2]; ns = (long)d[3]; nd = (long)d[4]; np = (long)d[5];
  require(2 * nq == nnz(TICK(_sparsity_in)(0)) && ns == nnz(TICK(_sparsity_in)(2)) &&
          np == nnz(TICK(_sparsity_in)(3)) && nd == nnz(TICK(_sparsity_out)(2)) &&
          nx == nnz(PLANT(_sparsity_in)(0)), "case sizes do not match the generated functions");
  require(count == 9 + nx + ns + np + steps * 3 * nq + 2 * steps * nq + 5 * steps * 2 * nq,
          "case file has the wrong length");
  require(0 <= ticks && ticks <= steps, "TICKS must be in 0 .. steps");
  io.steps = ticks; io.dt = d[6]; io.friction = d[7]; io.q_quantum = d[8];
  p = d + 9;
  io.x0 = p; p += nx;
  io.s0 = p; p += ns;
  io.p = p; p += np;
  io.ref = p; p += steps * 3 * nq;
  io.f_add = p; p += steps * nq;
  io.loe = p; p += steps * nq;
  io.noise = p; p += steps * 2 * nq;
  io.gain = p; p += steps * 2 * nq;
  io.offset = p; p += steps * 2 * nq;
  io.stuck = p; p += steps * 2 * nq;
  io.invalid = p;
  io.x = malloc((steps + 1) * nx * sizeof(casadi_real));
  io.s = malloc((steps + 1) * ns * sizeof(casadi_real));
  io.y = malloc((steps + 1) * 2 * nq * sizeof(casadi_real));
  io.tau = malloc((steps + 1) * nq * sizeof(casadi_real));
  io.diag = malloc((steps + 1) * nd * sizeof(casadi_real));
  status = FN(&io, iw, w);
  return status != 0 || io.x[0] == 12345.678;
}
#endif
