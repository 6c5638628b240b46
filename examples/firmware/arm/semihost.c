/* ARM semihosting calls (see semihost.h). */
#include "semihost.h"

#define SYS_WRITE0 0x04
#define SYS_EXIT 0x18
#define SYS_EXIT_EXTENDED 0x20
#define ADP_STOPPED_APPLICATION_EXIT 0x20026

static int sh_call(int op, const void* arg) {
  register int r0 __asm("r0") = op;
  register const void* r1 __asm("r1") = arg;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

void sh_puts(const char* s) { (void)sh_call(SYS_WRITE0, s); }

void sh_put_kv(const char* key, long value) {
  char buf[96];
  char digits[24];
  int n = 0, d = 0;
  unsigned long v = value < 0 ? 0ul - (unsigned long)value : (unsigned long)value;
  while (*key && n < 64) buf[n++] = *key++;
  buf[n++] = '=';
  if (value < 0) buf[n++] = '-';
  do {
    digits[d++] = (char)('0' + (int)(v % 10));
    v /= 10;
  } while (v);
  while (d) buf[n++] = digits[--d];
  buf[n++] = '\n';
  buf[n] = 0;
  sh_puts(buf);
}

void sh_exit(int code) {
  /* SYS_EXIT_EXTENDED carries the status; plain SYS_EXIT only "success" */
  static unsigned block[2];
  block[0] = ADP_STOPPED_APPLICATION_EXIT;
  block[1] = (unsigned)code;
  (void)sh_call(SYS_EXIT_EXTENDED, block);
  (void)sh_call(SYS_EXIT, (const void*)ADP_STOPPED_APPLICATION_EXIT);
  for (;;) {
  }
}
