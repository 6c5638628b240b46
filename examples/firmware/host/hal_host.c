/* HAL for the host build: the simulated arm of sim_plant.c (double) is the hardware.
 * Compiled with the firmware's casadi_real (float or double); converts at the boundary,
 * as a board's drivers convert encoder counts and PWM duty. */
#include <stdio.h>

#include "ftc_app.h"
#include "ftc_hal.h"
#include "sim_plant.h"

casadi_real ftc_hal_init(void) { return (casadi_real)sim_dt(); }

int ftc_hal_wait_tick(void) { return sim_done(); }

void ftc_hal_read_sensors(ftc_sensors* s) {
  double y[2 * FTC_NQ], qd[FTC_NQ];
  int i;
  sim_measure(y, qd);
  for (i = 0; i < 2 * FTC_NQ; ++i) s->y[i] = (casadi_real)y[i];
  for (i = 0; i < FTC_NQ; ++i) s->qd[i] = (casadi_real)qd[i];
}

void ftc_hal_read_setpoint(casadi_real ref[3 * FTC_NQ]) {
  double r[3 * FTC_NQ];
  int i;
  sim_setpoint(r);
  for (i = 0; i < 3 * FTC_NQ; ++i) ref[i] = (casadi_real)r[i];
}

static double tau_sent[FTC_NQ];

void ftc_hal_write_torque(const casadi_real tau[FTC_NQ]) {
  int i;
  for (i = 0; i < FTC_NQ; ++i) tau_sent[i] = (double)tau[i];
}

void ftc_hal_tick_done(void) {
  double s[FTC_APP_NS], d[FTC_APP_ND];
  const casadi_real* state = ftc_app_state();
  const casadi_real* diag = ftc_app_diag();
  int i;
  if (sim_apply(tau_sent)) fprintf(stderr, "plant step failed at tick %ld\n", sim_tick());
  for (i = 0; i < FTC_APP_NS; ++i) s[i] = (double)state[i];
  for (i = 0; i < FTC_APP_ND; ++i) d[i] = (double)diag[i];
  sim_log(tau_sent, s, FTC_APP_NS, d, FTC_APP_ND);
}

void ftc_hal_fault(int code) { fprintf(stderr, "tick %ld: servo fault %d\n", sim_tick(), code); }
