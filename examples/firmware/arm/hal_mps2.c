/* HAL for the MPS2-AN386 board model (Cortex-M4F, qemu): processor-in-the-loop.
 *
 *  - timer: SysTick at FTC_CPU_HZ, one interrupt per servo period; ftc_hal_wait_tick sleeps
 *    (wfi) until it fires and counts overruns (a period that ended before the tick did);
 *  - the arm: no motors on a board model, so the generated plant step (same float library)
 *    stands in for motors and encoders, advanced in ftc_hal_tick_done, i.e. after the
 *    torque is written and outside the measured time; an abrupt actuator fault from
 *    ftc_params.h is added to the applied torque;
 *  - set-point: the sinusoids of ftc_params.h as rotating phasors (sin, cos of the phase
 *    advanced by one fixed rotation per tick and renormalised): no trig call per tick and no
 *    time variable, so nothing loses resolution on long runs;
 *  - timing: SysTick's current value at the start of the tick, after the set-point is read
 *    (the law starts) and when the torque is written.  Under qemu -icount, SysTick counts
 *    instructions, not cycles: see board_report() and fwtool.py report.
 * A port to a real board keeps the timer part, replaces the arm by encoder/PWM drivers and
 * the set-point generator by its set-point link. */
#include <math.h>
#include <stdint.h>

#include "board.h"
#include "ftc_app.h"
#include "ftc_hal.h"
#include "ftc_params.h"
#include "semihost.h"

#ifndef FTC_CPU_HZ
#define FTC_CPU_HZ 25000000u   /* the MPS2 model's system clock; 168000000u on an STM32F4 */
#endif
#ifndef FTC_RUN_TICKS
#define FTC_RUN_TICKS 3000u    /* servo periods to run, then report (0: forever) */
#endif

#define SYST_CSR (*(volatile uint32_t*)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t*)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t*)0xE000E018u)

#define NQ FTC_NQ
#define SIN FTC_MATHR(sin)
#define COS FTC_MATHR(cos)
#define SQRT FTC_MATHR(sqrt)
#define TWO_PI FTC_REAL(6.283185307179586)

static volatile uint32_t pending;
static uint32_t reload;
static casadi_real period;

static uint32_t ticks, overruns, servo_faults, nonfinite;
static uint32_t t_start, t_law;
static uint64_t law_counts, tick_counts;
static uint32_t law_counts_max, tick_counts_max;

/* the stand-in arm */
static casadi_real x[FTC_NX], x_next[FTC_NX], tau_hold[NQ];
static casadi_real plant_w[FTC_SZ(plant_step, W) + 1];
static casadi_int plant_iw[FTC_SZ(plant_step, IW) + 1];
static const casadi_real friction_on = FTC_REAL(1.0);

/* the set-point generator */
static const casadi_real ref_offset[NQ] = FTC_PARAMS_REF_OFFSET;
static const casadi_real ref_amplitude[NQ] = FTC_PARAMS_REF_AMPLITUDE;
static const casadi_real ref_frequency[NQ] = FTC_PARAMS_REF_FREQUENCY;
static casadi_real ph_s[NQ], ph_c[NQ], rot_s[NQ], rot_c[NQ];   /* sin, cos of phase and step */
static casadi_real ref_now[3 * NQ];

/* tracking error statistics, per joint */
static casadi_real err_sq[NQ], err_sq_fault[NQ], err_max[NQ];
static uint32_t ticks_fault, fault_tick;

void SysTick_Handler(void) { pending++; }

static uint32_t elapsed(uint32_t from, uint32_t to) {   /* SysTick counts down */
  return from >= to ? from - to : from + (reload + 1u) - to;
}

/* q_d, qd_d, qdd_d at the current tick: offset + a b(u) sin(w t), u = t / ramp, with the
   quintic fade-in b(u) = 10u^3 - 15u^4 + 6u^5 (Sinusoid(..., ramp=) of ftc_core). */
static void setpoint(casadi_real* ref) {
  const casadi_real ramp = FTC_PARAMS_REF_RAMP;
  casadi_real u = (casadi_real)ticks * period / ramp, b = 1, db = 0, ddb = 0;
  int i;
  if (u < 1) {
    b = u * u * u * (FTC_REAL(10.0) + u * (FTC_REAL(-15.0) + FTC_REAL(6.0) * u));
    db = FTC_REAL(30.0) * u * u * (1 - u) * (1 - u) / ramp;
    ddb = FTC_REAL(60.0) * u * (1 - u) * (1 - 2 * u) / (ramp * ramp);
  }
  for (i = 0; i < NQ; ++i) {
    casadi_real w = TWO_PI * ref_frequency[i], a = ref_amplitude[i];
    casadi_real s = ph_s[i], c = ph_c[i];
    ref[i] = ref_offset[i] + a * b * s;
    ref[NQ + i] = a * (db * s + b * w * c);
    ref[2 * NQ + i] = a * (ddb * s + 2 * db * w * c - b * w * w * s);
  }
}

static void advance_phase(void) {
  int i;
  for (i = 0; i < NQ; ++i) {
    casadi_real s = ph_s[i] * rot_c[i] + ph_c[i] * rot_s[i];
    casadi_real c = ph_c[i] * rot_c[i] - ph_s[i] * rot_s[i];
    casadi_real k = (3 - (s * s + c * c)) / 2;   /* one Newton step back to s^2 + c^2 = 1 */
    ph_s[i] = k * s;
    ph_c[i] = k * c;
  }
}

casadi_real ftc_hal_init(void) {
  int i;
  period = FTC_PARAMS_DT;
  for (i = 0; i < NQ; ++i) {
    ph_s[i] = 0;
    ph_c[i] = 1;
    rot_s[i] = SIN(TWO_PI * ref_frequency[i] * period);
    rot_c[i] = COS(TWO_PI * ref_frequency[i] * period);
  }
  setpoint(ref_now);
  for (i = 0; i < FTC_NX; ++i) x[i] = 0;
  for (i = 0; i < NQ; ++i) {
    x[i] = ref_now[i];
    x[NQ + i] = ref_now[NQ + i];
    tau_hold[i] = 0;
  }
  fault_tick = (uint32_t)(FTC_PARAMS_FAULT_T0 / period + FTC_REAL(0.5));
  reload = (uint32_t)((float)FTC_CPU_HZ * (float)period + 0.5f) - 1u;
  SYST_RVR = reload;
  SYST_CVR = 0;
  SYST_CSR = 7u;   /* processor clock, interrupt, enable */
  return period;
}

int ftc_hal_wait_tick(void) {
  if (FTC_RUN_TICKS && ticks >= FTC_RUN_TICKS) return 1;
  __asm volatile("cpsid i" ::: "memory");
  while (!pending) {
    __asm volatile("wfi\n cpsie i\n isb\n cpsid i" ::: "memory");
  }
  if (pending > 1) overruns += pending - 1;
  pending = 0;
  __asm volatile("cpsie i" ::: "memory");
  t_start = SYST_CVR;
  return 0;
}

void ftc_hal_read_sensors(ftc_sensors* s) {
  int i;
  for (i = 0; i < NQ; ++i) {
    s->y[i] = s->y[NQ + i] = x[i];
    s->qd[i] = x[NQ + i];
  }
}

void ftc_hal_read_setpoint(casadi_real ref[3 * NQ]) {
  int i;
  setpoint(ref_now);
  for (i = 0; i < 3 * NQ; ++i) ref[i] = ref_now[i];
  t_law = SYST_CVR;
}

void ftc_hal_write_torque(const casadi_real tau[NQ]) {
  uint32_t t_end = SYST_CVR, law = elapsed(t_law, t_end), tick = elapsed(t_start, t_end);
  int i;
  for (i = 0; i < NQ; ++i) tau_hold[i] = tau[i];
  law_counts += law;
  tick_counts += tick;
  if (law > law_counts_max) law_counts_max = law;
  if (tick > tick_counts_max) tick_counts_max = tick;
}

void ftc_hal_tick_done(void) {
  const casadi_real* arg[FTC_SZ(plant_step, ARG)];
  casadi_real* res[FTC_SZ(plant_step, RES)];
  casadi_real applied[NQ];
  int i, fault_on = ticks >= fault_tick;   /* the fault acts from t = T0 on */
  for (i = 0; i < NQ; ++i) applied[i] = tau_hold[i];
  if (fault_on) applied[FTC_PARAMS_FAULT_JOINT] += FTC_PARAMS_FAULT_TORQUE;
  arg[0] = x; arg[1] = applied; arg[2] = &period; arg[3] = &friction_on;
  res[0] = x_next;
  if (FTC_FN(plant_step)(arg, res, plant_iw, plant_w, 0)) nonfinite++;
  for (i = 0; i < FTC_NX; ++i) {
    x[i] = x_next[i];
    if (!isfinite(x[i])) nonfinite++;
  }
  ticks++;
  advance_phase();
  setpoint(ref_now);   /* q_d at the new time, to score the state just reached */
  if (fault_on) ticks_fault++;
  for (i = 0; i < NQ; ++i) {
    casadi_real e = x[i] - ref_now[i], a = e < 0 ? -e : e;
    err_sq[i] += e * e;
    if (fault_on) err_sq_fault[i] += e * e;
    if (a > err_max[i]) err_max[i] = a;
  }
}

void ftc_hal_fault(int code) {
  (void)code;
  servo_faults++;
}

/* The calibration loop: 2 * n + 2 instructions (mov, n x (subs, bne), with the last bne not
   taken), timed like a tick. */
static uint32_t calibrate(uint32_t* insns) {
  uint32_t n = 5000u, t0, t1;
  *insns = 2u * n + 1u;
  (void)ftc_hal_wait_tick();
  t0 = SYST_CVR;
  __asm volatile("mov r0, %0\n1: subs r0, r0, #1\n bne 1b" : : "r"(n) : "r0", "cc");
  t1 = SYST_CVR;
  return elapsed(t0, t1);
}

static long nano(casadi_real v) { return (long)(v * FTC_REAL(1e9) + FTC_REAL(0.5)); }

int board_report(void) {
  extern uint32_t ftc_stack_used(void), ftc_stack_size(void);
  static const char* const rms_key[] = {"rms_nrad_j0", "rms_nrad_j1", "rms_nrad_j2", "rms_nrad_j3", "rms_nrad_j4",
                                        "rms_nrad_j5", "rms_nrad_j6", "rms_nrad_j7"};
  static const char* const fault_key[] = {"rms_fault_nrad_j0", "rms_fault_nrad_j1", "rms_fault_nrad_j2",
                                          "rms_fault_nrad_j3", "rms_fault_nrad_j4", "rms_fault_nrad_j5",
                                          "rms_fault_nrad_j6", "rms_fault_nrad_j7"};
  static const char* const max_key[] = {"max_nrad_j0", "max_nrad_j1", "max_nrad_j2", "max_nrad_j3", "max_nrad_j4",
                                        "max_nrad_j5", "max_nrad_j6", "max_nrad_j7"};
  const ftc_app_status* st = ftc_app_get_status();
  uint32_t calib_insns, calib_counts = calibrate(&calib_insns);
  int i, ok;
  sh_puts("ftc firmware (mps2-an386, Cortex-M4F, float)\n");
  sh_put_kv("ticks", (long)ticks);
  sh_put_kv("app_ticks", (long)st->ticks);
  sh_put_kv("overruns", (long)overruns);
  sh_put_kv("servo_faults", (long)servo_faults);
  sh_put_kv("nonfinite", (long)nonfinite);
  sh_put_kv("systick_hz", (long)FTC_CPU_HZ);
  sh_put_kv("law_counts", (long)law_counts);
  sh_put_kv("law_counts_max", (long)law_counts_max);
  sh_put_kv("tick_counts", (long)tick_counts);
  sh_put_kv("tick_counts_max", (long)tick_counts_max);
  sh_put_kv("calib_insns", (long)calib_insns);
  sh_put_kv("calib_counts", (long)calib_counts);
  sh_put_kv("stack_used", (long)ftc_stack_used());
  sh_put_kv("stack_size", (long)ftc_stack_size());
  for (i = 0; i < NQ && i < 8; ++i) {
    sh_put_kv(rms_key[i], nano(SQRT(err_sq[i] / (casadi_real)ticks)));
    sh_put_kv(fault_key[i], nano(ticks_fault ? SQRT(err_sq_fault[i] / (casadi_real)ticks_fault) : 0));
    sh_put_kv(max_key[i], nano(err_max[i]));
  }
  ok = ticks == FTC_RUN_TICKS && st->ticks == ticks && overruns == 0 && servo_faults == 0 && nonfinite == 0;
  sh_puts(ok ? "ftc: ok\n" : "ftc: FAILED\n");
  return ok ? 0 : 1;
}
