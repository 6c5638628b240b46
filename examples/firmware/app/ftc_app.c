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

/* The law state at the first tick (and after a fault): the generated init, which sets each
   entry to the start value declared with the layout (codegen/c_init.py).  The tick's observers
   start at the first readings and the measured velocity (0 without a tachometer: the arm is at
   rest at power-up), with no encoder failed; controller_step's estimates start at 0. */
static void law_reset(const ftc_sensors* first) {
#ifdef FTC_APP_FTC_TICK
  FTC_FN(ftc_tick_init)(first->y, first->qd, law_s);
#else
  (void)first;
  FTC_FN(controller_init)(law_s);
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

#ifdef FTC_APP_FTC_TICK
/* ---- the sensor-FTC reaction (docs/sensor_ftc.md) ---------------------------------------
   The tick latches a failed encoder and switches to the other by itself.  What it cannot do
   alone is decided here:
   - both encoders of a joint failed: no position is left to control it, so safe torque off
     (zero torque on every joint, FTC_APP_ERR_SENSORS; the brake is the board's business);
   - an unisolated disagreement (the tick keeps the encoder it had) lasting
     FTC_APP_UNISOLATED_TICKS: a controlled stop, the set-point frozen at the feedback
     estimate with zero velocity and acceleration, until ftc_app_init;
   - an unisolated disagreement beyond FTC_APP_UNISOLATED_LIMIT rad: the encoder in the loop may
     be the wrong one and the stop may not hold (a stuck reading), so safe torque off. */
#ifndef FTC_APP_UNISOLATED_TICKS
#define FTC_APP_UNISOLATED_TICKS 100
#endif
#ifndef FTC_APP_UNISOLATED_LIMIT
#define FTC_APP_UNISOLATED_LIMIT 0.1
#endif
static int stopping;                       /* controlled stop engaged */
static int torque_off;                     /* safe torque off, until ftc_app_init */
static casadi_real hold[3 * FTC_NQ];       /* its set-point */
static unsigned unisolated_ticks[FTC_NQ];

/* The set-point the law gets: the operator's, or the hold of a controlled stop. */
static const casadi_real* reaction_setpoint(void) { return stopping ? hold : setpoint; }

/* After a tick: FTC_APP_ERR_SENSORS (safe torque off from now on) if some joint lost both
   encoders or its unisolated disagreement passed FTC_APP_UNISOLATED_LIMIT, else FTC_APP_OK
   (and a controlled stop engaged once a disagreement stays unisolated too long). */
static int reaction_update(void) {
  int i, j;
  for (i = 0; i < FTC_NQ; ++i) {
    if (law_s_next[FTC_UC(_S_FAILP) + i] > FTC_REAL(0.5) && law_s_next[FTC_UC(_S_FAILB) + i] > FTC_REAL(0.5)) {
      torque_off = 1;
      return FTC_APP_ERR_SENSORS;
    }
    unisolated_ticks[i] = law_diag[FTC_UC(_DT_UNISOLATED) + i] > FTC_REAL(0.5) ? unisolated_ticks[i] + 1 : 0;
    if (unisolated_ticks[i] > 0 && FTC_MATHR(fabs)(law_diag[FTC_UC(_DT_D) + i]) > FTC_REAL(FTC_APP_UNISOLATED_LIMIT)) {
      torque_off = 1;
      status.stopped_joint = i;
      return FTC_APP_ERR_SENSORS;
    }
    if (!stopping && unisolated_ticks[i] >= FTC_APP_UNISOLATED_TICKS) {
      stopping = 1;
      status.stopped_joint = i;
      for (j = 0; j < FTC_NQ; ++j) {      /* hold where the feedback says each joint is */
        int backup = law_s_next[FTC_UC(_S_ACTIVE) + j] > FTC_REAL(0.5);
        hold[j] = law_s_next[(backup ? FTC_UC(_S_Q1B) : FTC_UC(_S_Q1P)) + j];
        hold[FTC_NQ + j] = hold[2 * FTC_NQ + j] = 0;
      }
    }
  }
  return FTC_APP_OK;
}
#define reaction_torque_off() torque_off
#else
static const casadi_real* reaction_setpoint(void) { return setpoint; }
static int reaction_update(void) { return FTC_APP_OK; }
#define reaction_torque_off() 0
#endif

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
  status.stopped_joint = -1;
#ifdef FTC_APP_FTC_TICK
  stopping = torque_off = 0;
  for (i = 0; i < FTC_NQ; ++i) unisolated_ticks[i] = 0;
#endif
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
  int i, ok = 1, reaction;
  ftc_hal_read_sensors(&sensors);
  ftc_hal_read_setpoint(setpoint);
  if (need_reset) {
    law_reset(&sensors);
    need_reset = 0;
  }
  status.ticks++;
  if (reaction_torque_off()) return tick_error(FTC_APP_ERR_SENSORS);
  if (law_step(&sensors, reaction_setpoint(), torque) != 0) return tick_error(FTC_APP_ERR_LAW);
  for (i = 0; i < FTC_NQ; ++i) ok &= isfinite(torque[i]) != 0;
  if (!ok) return tick_error(FTC_APP_ERR_NONFINITE);
  reaction = reaction_update();
  if (reaction != FTC_APP_OK) return tick_error(reaction);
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
