/* The servo application (see ftc_app.h).  C99, static buffers only. */
#include <math.h>

#include "ftc_app.h"
#include "ftc_hal.h"

/* ---- control law: the only block that names the generated function ------------------- */
#ifdef FTC_APP_FTC_TICK
#define FTC_LAW_NAME ftc_tick
#else
#define FTC_LAW_NAME controller_step
#endif
#define FTC_LAW FTC_FN(FTC_LAW_NAME)
#define FTC_LAW_SZ_ARG FTC_SZ(FTC_LAW_NAME, ARG)
#define FTC_LAW_SZ_RES FTC_SZ(FTC_LAW_NAME, RES)
#define FTC_LAW_SZ_IW FTC_SZ(FTC_LAW_NAME, IW)
#define FTC_LAW_SZ_W FTC_SZ(FTC_LAW_NAME, W)

static casadi_real law_w[FTC_LAW_SZ_W + 1];
static casadi_int law_iw[FTC_LAW_SZ_IW + 1];
static casadi_real law_p[FTC_APP_NP];
static casadi_real law_dt;
static casadi_real law_s[FTC_APP_NS], law_s_next[FTC_APP_NS];
static casadi_real law_diag[FTC_APP_ND];

/* The law state at the first tick (and after a fault). */
static void law_reset(const ftc_sensors* first) {
  int i;
  for (i = 0; i < FTC_APP_NS; ++i) law_s[i] = 0;
#ifdef FTC_APP_FTC_TICK
  /* observers start at the first readings and the measured velocity (0 without a
     tachometer: the arm is at rest at power-up); no encoder has failed yet (t_fail = -1) */
  for (i = 0; i < FTC_NQ; ++i) {
    law_s[FTC_UC(_S_Q1P) + i] = first->y[i];
    law_s[FTC_UC(_S_Q1B) + i] = first->y[FTC_NQ + i];
    law_s[FTC_UC(_S_Q2P) + i] = law_s[FTC_UC(_S_Q2B) + i] = first->qd[i];
    law_s[FTC_UC(_S_TFAILP) + i] = law_s[FTC_UC(_S_TFAILB) + i] = -1;
  }
#else
  (void)first;   /* controller_step: z_hat = f_hat = rho_hat = 0 */
#endif
}

/* One call of the generated law; 0 on success.  tau, law_s_next and law_diag are written. */
static int law_step(const ftc_sensors* in, const casadi_real* ref, casadi_real* tau) {
  const casadi_real* arg[FTC_LAW_SZ_ARG];
  casadi_real* res[FTC_LAW_SZ_RES];
#ifdef FTC_APP_FTC_TICK
  arg[0] = in->y;          /* both encoders: primary, backup */
  arg[1] = ref;
  arg[2] = law_s;
  arg[3] = law_p;
  arg[4] = &law_dt;
#else
  arg[0] = in->y;          /* q: the primary encoders */
  arg[1] = in->qd;
  arg[2] = ref;
  arg[3] = law_s;
  arg[4] = law_p;
  arg[5] = &law_dt;
#endif
  res[0] = tau;
  res[1] = law_s_next;
  res[2] = law_diag;
  return FTC_LAW(arg, res, law_iw, law_w, 0);
}
/* ---- end of the control law block ------------------------------------------------------ */

static ftc_app_status status;
static ftc_sensors sensors;
static casadi_real setpoint[3 * FTC_NQ];
static casadi_real torque[FTC_NQ];
static int need_reset = 1;

int ftc_app_init(const casadi_real params[FTC_APP_NP], casadi_real dt) {
  int i;
  if (!(dt > 0) || !isfinite(dt)) return FTC_APP_ERR_PARAM;
  for (i = 0; i < FTC_APP_NP; ++i) {
    if (!isfinite(params[i])) return FTC_APP_ERR_PARAM;
    law_p[i] = params[i];
  }
  law_dt = dt;
  for (i = 0; i < FTC_NQ; ++i) torque[i] = 0;
  status.ticks = status.faults = 0;
  status.last_error = FTC_APP_OK;
  need_reset = 1;
  return FTC_APP_OK;
}

static int tick_error(int code) {
  int i;
  for (i = 0; i < FTC_NQ; ++i) torque[i] = 0;
  ftc_hal_write_torque(torque);
  need_reset = 1;
  status.faults++;
  status.last_error = code;
  ftc_hal_fault(code);
  return code;
}

int ftc_app_tick(void) {
  int i, ok = 1;
  ftc_hal_read_sensors(&sensors);
  ftc_hal_read_setpoint(setpoint);
  if (need_reset) {
    law_reset(&sensors);
    need_reset = 0;
  }
  status.ticks++;
  if (law_step(&sensors, setpoint, torque) != 0) return tick_error(FTC_APP_ERR_LAW);
  for (i = 0; i < FTC_NQ; ++i) ok &= isfinite(torque[i]) != 0;
  if (!ok) return tick_error(FTC_APP_ERR_NONFINITE);
  ftc_hal_write_torque(torque);
  for (i = 0; i < FTC_APP_NS; ++i) law_s[i] = law_s_next[i];
  return FTC_APP_OK;
}

void ftc_app_run(void) {
  while (ftc_hal_wait_tick() == 0) {
    (void)ftc_app_tick();
    ftc_hal_tick_done();
  }
}

const ftc_app_status* ftc_app_get_status(void) { return &status; }
const casadi_real* ftc_app_torque(void) { return torque; }
const casadi_real* ftc_app_state(void) { return law_s; }
const casadi_real* ftc_app_diag(void) { return law_diag; }
