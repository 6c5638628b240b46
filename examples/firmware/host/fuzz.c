/* Random and extreme inputs into the generated functions, for -fsanitize=address,undefined.
 *   ftc_fuzz [ITERATIONS [SEED [BOUND]]]
 * Every input and output buffer, the arg/res arrays and the work vectors are allocated with
 * exactly the sizes the generated code declares, so ASan sees any access past them; outputs
 * and work are pre-filled with NaN, so a value read before it is written shows up as NaN.
 * Three phases per function, taking turns:
 *   bounded:   nominal inputs (inside the joint limits, default gains, dt = 1 ms) with a random
 *              subset of the entries replaced by finite extremes (not the parameters, not the
 *              tick's discrete state: counters, 0/1 flags, failure times) of magnitude
 *              <= BOUND (default 1e15: 0, -0, subnormals, +-1e3 .. 1e15, angles far out of
 *              range); with `all_finite` every output must be finite;
 *   unbounded: the same with extremes up to the type's max (1e300, DBL_MAX / FLT_MAX); with
 *              `first_finite` >= 1 output 0 (the torque) must be finite; other non-finite
 *              outputs are counted and printed, not failed (products overflow);
 *   any:       every entry of every input, parameters and dt included, may be NaN, +-Inf or any
 *              extreme, and arg/res pointers may be null (CasADi's calling convention allows
 *              it); with `first_finite` == 2 output 0 must still be finite, otherwise only the
 *              sanitizers judge this phase.
 * Exit status 0 and "fuzz: ok" when nothing was found.  To fuzz another function add one
 * FUZZ_ENTRY line (and, if it has new input names, a case in nominal()). */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ftc_params.h"
#include "ftc_robot.h"

#define NQ FTC_NQ
typedef casadi_real real;

typedef struct {
  const char* name;
  int (*fn)(const real**, real**, casadi_int*, real*, int);
  casadi_int (*n_in)(void);
  casadi_int (*n_out)(void);
  const casadi_int* (*sparsity_in)(casadi_int);
  const casadi_int* (*sparsity_out)(casadi_int);
  const char* (*name_in)(casadi_int);
  const char* (*name_out)(casadi_int);
  int (*work)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);
  int all_finite;    /* every output finite for finite inputs up to BOUND */
  int first_finite;  /* output 0 finite: 1 for every finite input, 2 for every input */
  const casadi_real* p;  /* nominal parameter vector (ftc_params.h) */
  int np;
} fuzz_fn;

static const casadi_real p_controller[] = FTC_PARAMS_P_CONTROLLER_STEP;
#ifdef FTC_FUZZ_TICK
static const casadi_real p_tick[] = FTC_PARAMS_P_FTC_TICK;
#endif

#define FUZZ_ENTRY(fname, all_finite, first_finite, p)                                    \
  {#fname, FTC_FN(fname), FTC_CAT(FTC_FN(fname), _n_in), FTC_CAT(FTC_FN(fname), _n_out),      \
   FTC_CAT(FTC_FN(fname), _sparsity_in), FTC_CAT(FTC_FN(fname), _sparsity_out),               \
   FTC_CAT(FTC_FN(fname), _name_in), FTC_CAT(FTC_FN(fname), _name_out),                       \
   FTC_CAT(FTC_FN(fname), _work), all_finite, first_finite, p, (int)(sizeof p / sizeof p[0])}

static const fuzz_fn functions[] = {
    FUZZ_ENTRY(controller_step, 1, 1, p_controller),
    FUZZ_ENTRY(plant_step, 0, 0, p_controller),
#ifdef FTC_FUZZ_TICK   /* the firmware tick; first_finite 2 once its torque is finite for NaN/Inf too */
    FUZZ_ENTRY(ftc_tick, 1, 1, p_tick),
#endif
};

/* ---- random numbers: xorshift64*, deterministic per seed ---- */
static unsigned long long rng_state;
static unsigned long long rnd(void) {
  rng_state ^= rng_state >> 12;
  rng_state ^= rng_state << 25;
  rng_state ^= rng_state >> 27;
  return rng_state * 2685821657736338717ull;
}
static double uniform(double lo, double hi) { return lo + (hi - lo) * (double)(rnd() >> 11) * (1.0 / 9007199254740992.0); }
static int chance(double p) { return uniform(0, 1) < p; }

static const double q_min[NQ] = FTC_UC(_Q_MIN), q_max[NQ] = FTC_UC(_Q_MAX);
static const double qd_max[NQ] = FTC_UC(_QD_MAX), tau_max[NQ] = FTC_UC(_TAU_MAX);

static double bound = 1e15;   /* the bounded phase's largest extreme (command line) */

static real finite_extreme(double finite_max) {
  static const double values[] = {0.0, -0.0, 1e-300, -1e-300, 1e-40, 1e-10, 1e3, -1e3, 1e6, -1e6,
                                  1e9, -1e9, 1e15, -1e15, 1e30, -1e30, 3e38, -3e38, 1e100, -1e100,
                                  1e300, -1e300, DBL_MAX, -DBL_MAX, 100.0, -100.0, 1e4, -1e4};
  double v = values[rnd() % (sizeof values / sizeof values[0])], top = finite_max;
  if (sizeof(real) == sizeof(float) && top > (double)FLT_MAX) top = (double)FLT_MAX;
  if (chance(0.3)) v *= uniform(0.5, 2.0);
  if (fabs(v) > top) v = v > 0 ? top : -top;
  return (real)v;
}

static real any_extreme(void) {
  switch (rnd() % 4) {
    case 0: return (real)NAN;
    case 1: return (real)(chance(0.5) ? INFINITY : -INFINITY);
    default: return finite_extreme(DBL_MAX);
  }
}

/* A nominal value of entry i of the input called `name` of function f. */
static real nominal(const fuzz_fn* f, const char* name, casadi_int i) {
  int j = (int)(i % NQ), block = (int)(i / NQ);
  if (!strcmp(name, "q")) return (real)uniform(q_min[j], q_max[j]);
  if (!strcmp(name, "qd")) return (real)uniform(-1.5 * qd_max[j], 1.5 * qd_max[j]);
  if (!strcmp(name, "tau")) return (real)uniform(-tau_max[j], tau_max[j]);
  if (!strcmp(name, "dt")) return FTC_REAL(1e-3);
  if (!strcmp(name, "friction")) return (real)(rnd() % 2);
  if (!strcmp(name, "p")) return i < f->np ? f->p[i] : 0;
  if (!strcmp(name, "y")) return (real)uniform(q_min[j], q_max[j]);   /* encoders [primary, backup] */
#ifdef FTC_FUZZ_TICK
  if (!strcmp(name, "s")) {     /* tick state: the generated start from readings in the joint
                                   range (each encoder its own) and velocities, nothing failed */
    static real start[FTC_UC(_NS)];
    if (i == 0) {
      real y[2 * NQ], qd[NQ];
      int k;
      for (k = 0; k < 2 * NQ; ++k) y[k] = (real)uniform(q_min[k % NQ], q_max[k % NQ]);
      for (k = 0; k < NQ; ++k) qd[k] = (real)uniform(-qd_max[k], qd_max[k]);
      FTC_FN(ftc_tick_init)(y, qd, start);
    }
    return start[i];
  }
#endif
  if (!strcmp(name, "ref")) {   /* [q_d, qd_d, qdd_d] */
    if (block == 0) return (real)uniform(q_min[j], q_max[j]);
    if (block == 1) return (real)uniform(-qd_max[j], qd_max[j]);
    return (real)uniform(-20, 20);
  }
  if (!strcmp(name, "x")) {     /* [q, qd, z] */
    if (block == 0) return (real)uniform(q_min[j], q_max[j]);
    if (block == 1) return (real)uniform(-1.5 * qd_max[j], 1.5 * qd_max[j]);
    return (real)uniform(-2e-3, 2e-3);
  }
  if (!strcmp(name, "xc")) {    /* [z_hat, f_hat, rho_hat] */
    if (block == 0) return (real)uniform(-2e-3, 2e-3);
    if (block == 1) return (real)uniform(-0.8 * tau_max[j], 0.8 * tau_max[j]);
    return (real)uniform(0, 0.9);
  }
  return (real)uniform(-1, 1);
}

/* Entries the bounded and unbounded phases keep nominal: parameters, and the tick's discrete
   state (counters, 0/1 flags, failure times), which only the tick itself writes. */
static int fixed(const char* name, casadi_int k) {
  if (!strcmp(name, "p") || !strcmp(name, "dt") || !strcmp(name, "friction")) return 1;
#ifdef FTC_FUZZ_TICK
  if (!strcmp(name, "s")) return k >= FTC_UC(_S_CNTP);
#endif
  (void)k;
  return 0;
}

static casadi_int nnz(const casadi_int* sp) {
  /* CasADi's compact sparsity: {nrow, ncol, 1} is dense, else {nrow, ncol, colind[ncol+1], row[nnz]} */
  return sp[2] == 1 ? sp[0] * sp[1] : sp[2 + sp[1]];
}

static void* xmalloc(size_t bytes) {
  void* p = malloc(bytes ? bytes : 1);
  if (!p) {
    fputs("fuzz: out of memory\n", stderr);
    exit(2);
  }
  return p;
}

enum { BOUNDED, UNBOUNDED, ANY };
#define FUZZ_REPORT 3   /* failing input sets printed per function */
static long nonfinite_any;   /* output 0 non-finite in the any phase (NaN/Inf inputs) */

static long fuzz(const fuzz_fn* f, long iterations, long* nonfinite_by_output) {
  casadi_int sz_arg, sz_res, sz_iw, sz_w, n_in = f->n_in(), n_out = f->n_out(), i, k;
  const real** arg;
  real **res, **in, **out, *w;
  casadi_int* iw;
  long it, failures = 0;
  f->work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  arg = (const real**)xmalloc((size_t)sz_arg * sizeof *arg);
  res = (real**)xmalloc((size_t)sz_res * sizeof *res);
  in = (real**)xmalloc((size_t)n_in * sizeof *in);
  out = (real**)xmalloc((size_t)n_out * sizeof *out);
  iw = (casadi_int*)xmalloc((size_t)sz_iw * sizeof *iw);
  w = (real*)xmalloc((size_t)sz_w * sizeof *w);
  for (i = 0; i < n_in; ++i) in[i] = (real*)xmalloc((size_t)nnz(f->sparsity_in(i)) * sizeof(real));
  for (i = 0; i < n_out; ++i) out[i] = (real*)xmalloc((size_t)nnz(f->sparsity_out(i)) * sizeof(real));
  for (it = 0; it < iterations; ++it) {
    int phase = (int)(it % 3);
    double p_extreme = phase == ANY ? uniform(0, 1) : (it % 6 == 0 ? 0.0 : uniform(0, 0.5));
    for (i = 0; i < sz_arg; ++i) arg[i] = 0;    /* entries past n_in: the function's own */
    for (i = 0; i < sz_res; ++i) res[i] = 0;
    for (i = 0; i < n_in; ++i) {
      const char* name = f->name_in(i);
      casadi_int m = nnz(f->sparsity_in(i));
      for (k = 0; k < m; ++k) {
        real v = nominal(f, name, k);
        if (phase == ANY ? chance(p_extreme) : (!fixed(name, k) && chance(p_extreme)))
          v = phase == ANY ? any_extreme() : finite_extreme(phase == BOUNDED ? bound : DBL_MAX);
        in[i][k] = v;
      }
      arg[i] = phase == ANY && chance(0.05) ? 0 : in[i];
    }
    for (i = 0; i < n_out; ++i) {
      casadi_int m = nnz(f->sparsity_out(i));
      for (k = 0; k < m; ++k) out[i][k] = (real)NAN;   /* every output must be written */
      res[i] = phase == ANY && chance(0.05) ? 0 : out[i];
    }
    for (k = 0; k < sz_w; ++k) w[k] = (real)NAN;        /* work is scratch: nothing read before written */
    if (f->fn(arg, res, iw, w, 0) != 0) {
      fprintf(stderr, "fuzz: %s returned nonzero at iteration %ld\n", f->name, it);
      failures++;
    }
    for (i = 0; i < n_out && phase != ANY; ++i) {
      casadi_int m = nnz(f->sparsity_out(i));
      int must = (phase == BOUNDED && f->all_finite) || (i == 0 && f->first_finite >= 1);
      for (k = 0; k < m; ++k)
        if (!isfinite(out[i][k])) {
          if (must && failures < FUZZ_REPORT) {
            casadi_int a, e;
            fprintf(stderr, "fuzz: %s: output %s[%ld] not finite for finite inputs (%s phase, iteration %ld); inputs:\n",
                    f->name, f->name_out(i), (long)k, phase == BOUNDED ? "bounded" : "unbounded", it);
            for (a = 0; a < n_in; ++a) {
              fprintf(stderr, "  %s:", f->name_in(a));
              for (e = 0; e < nnz(f->sparsity_in(a)); ++e) fprintf(stderr, " %.9g", (double)in[a][e]);
              fputc('\n', stderr);
            }
          }
          if (must) failures++;
          else nonfinite_by_output[i]++;
          break;
        }
    }
    if (phase == ANY && res[0]) {
      for (k = 0; k < nnz(f->sparsity_out(0)); ++k)
        if (!isfinite(out[0][k])) {
          nonfinite_any++;
          break;
        }
    }
    if (phase == ANY && f->first_finite == 2 && res[0]) {
      for (k = 0; k < nnz(f->sparsity_out(0)); ++k)
        if (!isfinite(out[0][k])) {
          fprintf(stderr, "fuzz: %s: output %s[%ld] not finite (any input, iteration %ld)\n", f->name,
                  f->name_out(0), (long)k, it);
          failures++;
          break;
        }
    }
  }
  for (i = 0; i < n_in; ++i) free(in[i]);
  for (i = 0; i < n_out; ++i) free(out[i]);
  free(arg); free(res); free(in); free(out); free(iw); free(w);
  return failures;
}

int main(int argc, char** argv) {
  long iterations = argc > 1 ? atol(argv[1]) : 20000, failures = 0;
  size_t j;
  rng_state = argc > 2 ? strtoull(argv[2], 0, 10) | 1u : 0x9E3779B97F4A7C15ull;
  if (argc > 3) bound = strtod(argv[3], 0);
  for (j = 0; j < sizeof functions / sizeof functions[0]; ++j) {
    long nonfinite[16] = {0}, fails;
    nonfinite_any = 0;
    fails = fuzz(&functions[j], iterations, nonfinite);
    casadi_int i;
    printf("fuzz: %s: %ld iterations (%s, bound %g), %ld failures", functions[j].name, iterations,
           sizeof(real) == sizeof(float) ? "float" : "double", bound, fails);
    for (i = 0; i < functions[j].n_out() && i < 16; ++i)
      if (nonfinite[i])
        printf("; %s non-finite in %ld calls with finite inputs%s (not checked)", functions[j].name_out(i),
               nonfinite[i], functions[j].all_finite ? " beyond the bound" : "");
    if (nonfinite_any)
      printf("; %s non-finite in %ld calls with NaN/Inf inputs (not checked)", functions[j].name_out(0), nonfinite_any);
    printf("\n");
    failures += fails;
  }
  puts(failures ? "fuzz: FAILED" : "fuzz: ok");
  return failures ? 1 : 0;
}
