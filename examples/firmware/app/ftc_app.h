/* The servo application: one fixed-rate loop around the generated control law.
 *
 *   casadi_real dt = ftc_hal_init();
 *   ftc_app_init(params, dt);      params: FTC_APP_NP values, layout in manifest.json
 *   ftc_app_run();                 wait for the timer, tick, repeat
 *
 * Everything is in static buffers sized by the generated header's macros; no heap. */
#ifndef FTC_APP_H
#define FTC_APP_H

#include "ftc_robot.h"

/* The control law the firmware runs and its sizes.  Default: <robot>_controller_step
   (q, qd, ref, xc, p, dt -> tau, xc_next, diag).  With -DFTC_APP_FTC_TICK:
   <robot>_ftc_tick (y, ref, s, p, dt -> tau, s_next, diag): two encoders per joint,
   observers, isolation and control in one call.  The switch is these three sizes and the
   "control law" block of ftc_app.c, nothing else. */
#ifdef FTC_APP_FTC_TICK
#define FTC_APP_NS FTC_UC(_NS)    /* tick state */
#define FTC_APP_ND FTC_UC(_NDT)   /* tick diagnostics */
#define FTC_APP_NP FTC_UC(_NPT)   /* tick parameters */
#else
#define FTC_APP_NS FTC_UC(_NC)    /* law state */
#define FTC_APP_ND FTC_UC(_ND)    /* law diagnostics */
#define FTC_APP_NP FTC_UC(_NP)    /* law parameters */
#endif

enum {
  FTC_APP_OK = 0,
  FTC_APP_ERR_LAW = 1,        /* the generated function returned nonzero */
  FTC_APP_ERR_NONFINITE = 2,  /* it returned a NaN/Inf torque: zero torque, law state reset */
  FTC_APP_ERR_PARAM = 3,      /* ftc_app_init: a non-finite parameter or dt <= 0 */
  FTC_APP_ERR_SENSORS = 4     /* FTC tick: both encoders of a joint failed: safe torque off */
};

typedef struct {
  unsigned long ticks;    /* servo ticks run */
  unsigned long faults;   /* ticks that ended in zero torque (FTC_APP_ERR_*) */
  int last_error;
  int stopped_joint;      /* FTC tick: the joint whose unisolated disagreement engaged the
                             controlled stop (set-point held), or -1 */
} ftc_app_status;

int ftc_app_init(const casadi_real params[FTC_APP_NP], casadi_real dt);
/* One servo tick: sensors and set-point in, law, torque out.  Returns FTC_APP_OK or an error
   (the torque written is zero then). */
int ftc_app_tick(void);
/* The fixed-rate loop: until ftc_hal_wait_tick() says stop. */
void ftc_app_run(void);

const ftc_app_status* ftc_app_get_status(void);
const casadi_real* ftc_app_torque(void);   /* FTC_NQ, last torque written */
const casadi_real* ftc_app_state(void);    /* FTC_APP_NS, law state after the last tick */
const casadi_real* ftc_app_diag(void);     /* FTC_APP_ND, law diagnostics of the last tick */

#endif /* FTC_APP_H */
