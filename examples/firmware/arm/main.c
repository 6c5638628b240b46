/* Target build of the servo firmware (Cortex-M4F): compiled-in gains, the fixed-rate loop. */
#include "board.h"
#include "ftc_app.h"
#include "ftc_hal.h"
#include "ftc_params.h"
#include "semihost.h"

static const casadi_real params[] = FTC_PARAMS_P;
typedef char ftc_params_match_the_law[sizeof params / sizeof params[0] == FTC_APP_NP ? 1 : -1];

int main(void) {
  if (ftc_app_init(params, ftc_hal_init()) != FTC_APP_OK) {
    sh_puts("ftc: bad parameters\n");
    return 2;
  }
  ftc_app_run();
  return board_report();
}
