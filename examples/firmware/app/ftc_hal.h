/* The thin hardware abstraction the servo firmware runs on.  One implementation per target:
 *   host/hal_host.c   software-in-the-loop: the generated plant step (double) is the arm,
 *                     the scenario file gives set-points and actuator faults, a CSV logs
 *   arm/hal_mps2.c    Cortex-M4F on the MPS2-AN386 board model (qemu): SysTick is the servo
 *                     timer, a float plant step stands in for the motors and encoders
 * A board port implements the same seven functions over its timer, encoder, PWM/DAC and
 * set-point link drivers.  All values are SI at the joint (rad, rad/s, N m). */
#ifndef FTC_HAL_H
#define FTC_HAL_H

#include "ftc_robot.h"

/* What the servo reads each tick. */
typedef struct {
  casadi_real y[2 * FTC_NQ];  /* encoder positions: primary[0..n), backup[n..2n), rad */
  casadi_real qd[FTC_NQ];     /* measured joint velocity (tachometer), rad/s; the FTC tick's
                                 observers estimate it from y and will not read this */
} ftc_sensors;

/* Set up clocks, timer, I/O.  Returns the servo period in s. */
casadi_real ftc_hal_init(void);
/* Block until the next servo period starts.  Returns nonzero to leave the servo loop
   (end of a simulation scenario, shutdown request). */
int ftc_hal_wait_tick(void);
void ftc_hal_read_sensors(ftc_sensors* s);
/* The set-point for this tick: [q_d, qd_d, qdd_d], 3n values. */
void ftc_hal_read_setpoint(casadi_real ref[3 * FTC_NQ]);
/* Command the joint torques (held until the next call). */
void ftc_hal_write_torque(const casadi_real tau[FTC_NQ]);
/* The tick is over (torque written): kick the watchdog, send telemetry, log. */
void ftc_hal_tick_done(void);
/* Something is wrong (code: FTC_APP_ERR_*); the torque written is already zero. */
void ftc_hal_fault(int code);

#endif /* FTC_HAL_H */
