/* Host (software-in-the-loop) build of the servo firmware:
 *   ftc_host SCENARIO OUT.csv
 * runs the firmware's loop (ftc_app_run) against the simulated arm of sim_plant.c and writes
 * one CSV row per tick.  Exit status 0 if every tick ran without a servo fault. */
#include <stdio.h>

#include "ftc_app.h"
#include "ftc_hal.h"
#include "sim_plant.h"

int main(int argc, char** argv) {
  static casadi_real p[FTC_APP_NP];
  const double* p_file;
  const ftc_app_status* st;
  int np, i, err;
  if (argc != 3) {
    fprintf(stderr, "usage: %s SCENARIO OUT.csv\n", argv[0]);
    return 2;
  }
  if (sim_open(argv[1], argv[2])) return 2;
  p_file = sim_params(&np);
  if (np != FTC_APP_NP) {
    fprintf(stderr, "%s: p has %d values, the control law takes %d\n", argv[1], np, FTC_APP_NP);
    return 2;
  }
  for (i = 0; i < FTC_APP_NP; ++i) p[i] = (casadi_real)p_file[i];
  err = ftc_app_init(p, ftc_hal_init());
  if (err) {
    fprintf(stderr, "ftc_app_init: error %d\n", err);
    return 2;
  }
  ftc_app_run();
  st = ftc_app_get_status();
  printf("ticks %lu faults %lu casadi_real %s\n", st->ticks, st->faults,
         sizeof(casadi_real) == sizeof(float) ? "float" : "double");
  if (sim_close()) return 2;
  return st->faults ? 1 : 0;
}
