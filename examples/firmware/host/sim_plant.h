/* The simulated arm for the host build: the generated plant step in double, driven by a
 * scenario file, logging a CSV.  Always compiled in double, whatever casadi_real the
 * firmware uses: it calls a copy of <robot>_plant_step whose symbols are renamed to
 * ftcsim_<robot>_plant_step (objcopy, see mk/firmware.mk), so a float firmware and this
 * double plant link into one program.
 *
 * Scenario file (text; numbers as Python's repr, so doubles round-trip exactly): a first
 * line "ftc-scenario 1", then records "<key> <count> <values...>" in any order:
 *   nq 1 n | steps 1 N | dt 1 s | friction 1 0/1 | q_quantum 1 rad (optional, 0)
 *   x0 nx          plant state [q, qd, z] at t = 0
 *   p  np          control-law parameters (manifest layout)
 *   ref N*3n       per tick [q_d, qd_d, qdd_d]
 *   f_add N*n      additive actuator fault torque, N m (optional, 0)
 *   loe N*n        loss of effectiveness rho (optional, 0)
 *   q_noise N*n, v_noise N*n   sensor noise (optional, 0)
 * Per tick k, exactly as <robot>_closed_loop in <robot>_sim.c (= ftc_core.simulate):
 *   q_meas = x_k[q] + q_noise_k (quantised when q_quantum > 0), v_meas = x_k[qd] + v_noise_k,
 *   the firmware computes tau_k, applied = (1 - loe_k) tau_k + f_add_k, x_{k+1} = plant(x_k).
 * CSV: a header, then one row per tick: t_{k+1}, x_{k+1} (nx), tau_k (n), law state after
 * tick k, law diagnostics of tick k; "%.17g", so values round-trip. */
#ifndef FTC_SIM_PLANT_H
#define FTC_SIM_PLANT_H

int sim_open(const char* scenario_path, const char* csv_path);  /* 0: ok; else message on stderr */
int sim_close(void);                                             /* 0: ok (CSV flushed) */
int sim_nq(void);
double sim_dt(void);
const double* sim_params(int* count);
long sim_steps(void);
long sim_tick(void);                 /* ticks done */
int sim_done(void);
/* y: 2n encoder readings (primary = backup = q_meas), qd: n velocity readings */
void sim_measure(double* y, double* qd);
void sim_setpoint(double* ref);
/* The torque of tick k: applies the faults and advances the plant by dt. */
int sim_apply(const double* tau);
/* The row of tick k (after sim_apply), then k += 1. */
void sim_log(const double* tau, const double* s, int ns, const double* diag, int nd);

#endif /* FTC_SIM_PLANT_H */
