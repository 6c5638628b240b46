/* Board support of the MPS2-AN386 target beyond the HAL. */
#ifndef FTC_BOARD_H
#define FTC_BOARD_H

/* After the servo loop: print the run's statistics over semihosting; 0 if it went well. */
int board_report(void);

#endif /* FTC_BOARD_H */
