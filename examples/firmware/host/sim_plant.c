/* The simulated arm for the host build (see sim_plant.h).  Double, host only. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ftc_robot.h"
#include "sim_plant.h"

typedef char sim_plant_needs_double[sizeof(casadi_real) == sizeof(double) ? 1 : -1];

#define SIM_PLANT FTC_CAT(ftcsim_, FTC_FN(plant_step))
int SIM_PLANT(const double** arg, double** res, casadi_int* iw, double* w, int mem);

#define NQ FTC_NQ
#define NX FTC_NX

static struct {
  long steps, k;
  double dt, friction, q_quantum;
  double x[NX], x_next[NX];
  double *p, *ref, *f_add, *loe, *q_noise, *v_noise, *encoder_add;
  int np;
  FILE* csv;
  int header_done;
} S;

static casadi_int plant_iw[FTC_SZ(plant_step, IW) + 1];
static double plant_w[FTC_SZ(plant_step, W) + 1];

static int fail(const char* path, const char* what, const char* key) {
  fprintf(stderr, "%s: %s%s%s\n", path, what, key ? " " : "", key ? key : "");
  return 1;
}

static double* read_values(FILE* f, long count) {
  double* v = (double*)malloc((size_t)(count > 0 ? count : 1) * sizeof(double));
  long i;
  if (!v) return NULL;
  for (i = 0; i < count; ++i)
    if (fscanf(f, "%lf", &v[i]) != 1) {
      free(v);
      return NULL;
    }
  return v;
}

static double* zeros(long count) { return (double*)calloc((size_t)(count > 0 ? count : 1), sizeof(double)); }

int sim_open(const char* path, const char* csv_path) {
  FILE* f = fopen(path, "r");
  char key[64];
  int version = 0;
  long count, nq = -1, nx_seen = 0;
  double *steps = NULL, *dt = NULL, *friction = NULL, *quantum = NULL;
  memset(&S, 0, sizeof S);
  if (!f) return fail(path, "cannot open", NULL);
  if (fscanf(f, "ftc-scenario %d", &version) != 1 || version != 1) return fail(path, "not an ftc-scenario 1 file", NULL);
  while (fscanf(f, "%63s %ld", key, &count) == 2) {
    double* v = read_values(f, count);
    if (!v) return fail(path, "bad values for", key);
    if (!strcmp(key, "nq")) { nq = (long)v[0]; free(v); }
    else if (!strcmp(key, "steps")) steps = v;
    else if (!strcmp(key, "dt")) dt = v;
    else if (!strcmp(key, "friction")) friction = v;
    else if (!strcmp(key, "q_quantum")) quantum = v;
    else if (!strcmp(key, "x0")) {
      if (count != NX) return fail(path, "x0 must have NX values", NULL);
      memcpy(S.x, v, sizeof S.x);
      free(v);
      nx_seen = 1;
    }
    else if (!strcmp(key, "p")) { S.p = v; S.np = (int)count; }
    else if (!strcmp(key, "ref")) S.ref = v;
    else if (!strcmp(key, "f_add")) S.f_add = v;
    else if (!strcmp(key, "loe")) S.loe = v;
    else if (!strcmp(key, "q_noise")) S.q_noise = v;
    else if (!strcmp(key, "v_noise")) S.v_noise = v;
    else if (!strcmp(key, "encoder_add")) S.encoder_add = v;   /* steps x 2 NQ: a sensor fault */
    else { free(v); return fail(path, "unknown key", key); }
  }
  fclose(f);
  if (nq != NQ) return fail(path, "nq does not match the robot", NULL);
  if (!steps || !dt || !friction || !nx_seen || !S.p || !S.ref) return fail(path, "missing steps, dt, friction, x0, p or ref", NULL);
  S.steps = (long)steps[0];
  S.dt = dt[0];
  S.friction = friction[0];
  S.q_quantum = quantum ? quantum[0] : 0.0;
  free(steps); free(dt); free(friction); free(quantum);
  if (!S.f_add) S.f_add = zeros(S.steps * NQ);
  if (!S.loe) S.loe = zeros(S.steps * NQ);
  if (!S.q_noise) S.q_noise = zeros(S.steps * NQ);
  if (!S.v_noise) S.v_noise = zeros(S.steps * NQ);
  if (!S.encoder_add) S.encoder_add = zeros(S.steps * 2 * NQ);
  S.csv = fopen(csv_path, "w");
  if (!S.csv) return fail(csv_path, "cannot write", NULL);
  return 0;
}

int sim_close(void) {
  int bad = S.csv ? fclose(S.csv) != 0 : 1;
  free(S.p); free(S.ref); free(S.f_add); free(S.loe); free(S.q_noise); free(S.v_noise); free(S.encoder_add);
  memset(&S, 0, sizeof S);
  return bad;
}

int sim_nq(void) { return NQ; }
double sim_dt(void) { return S.dt; }
const double* sim_params(int* count) { *count = S.np; return S.p; }
long sim_steps(void) { return S.steps; }
long sim_tick(void) { return S.k; }
int sim_done(void) { return S.k >= S.steps; }

void sim_measure(double* y, double* qd) {
  int i;
  for (i = 0; i < NQ; ++i) {
    double reading = S.x[i] + S.q_noise[S.k * NQ + i];
    double q = S.q_quantum > 0 ? S.q_quantum * floor(reading / S.q_quantum + 0.5) : reading;
    y[i] = q + S.encoder_add[S.k * 2 * NQ + i];             /* NaN: a failed reading */
    y[NQ + i] = q + S.encoder_add[S.k * 2 * NQ + NQ + i];
    qd[i] = S.x[NQ + i] + S.v_noise[S.k * NQ + i];
  }
}

void sim_setpoint(double* ref) { memcpy(ref, S.ref + S.k * 3 * NQ, 3 * NQ * sizeof(double)); }

int sim_apply(const double* tau) {
  const double* arg[FTC_SZ(plant_step, ARG)];
  double* res[FTC_SZ(plant_step, RES)];
  double applied[NQ];
  int i;
  for (i = 0; i < NQ; ++i) applied[i] = (1 - S.loe[S.k * NQ + i]) * tau[i] + S.f_add[S.k * NQ + i];
  arg[0] = S.x; arg[1] = applied; arg[2] = &S.dt; arg[3] = &S.friction;
  res[0] = S.x_next;
  if (SIM_PLANT(arg, res, plant_iw, plant_w, 0)) return 1;
  memcpy(S.x, S.x_next, sizeof S.x);
  return 0;
}

static void row(const char* name, int count) {
  int i;
  for (i = 0; i < count; ++i) fprintf(S.csv, ",%s%d", name, i);
}

void sim_log(const double* tau, const double* s, int ns, const double* diag, int nd) {
  int i;
  if (!S.header_done) {
    fputs("t", S.csv);
    row("x", NX); row("tau", NQ); row("s", ns); row("diag", nd);
    fputc('\n', S.csv);
    S.header_done = 1;
  }
  S.k++;
  fprintf(S.csv, "%.17g", (double)S.k * S.dt);
  for (i = 0; i < NX; ++i) fprintf(S.csv, ",%.17g", S.x[i]);
  for (i = 0; i < NQ; ++i) fprintf(S.csv, ",%.17g", tau[i]);
  for (i = 0; i < ns; ++i) fprintf(S.csv, ",%.17g", s[i]);
  for (i = 0; i < nd; ++i) fprintf(S.csv, ",%.17g", diag[i]);
  fputc('\n', S.csv);
}
