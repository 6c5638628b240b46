/* ARM semihosting (bkpt 0xAB): console output and exit status through the debugger or qemu
 * (-semihosting-config enable=on,target=native).  Without a debugger attached a real board
 * stops at the bkpt: this is for the board model and for bench debugging only. */
#ifndef FTC_SEMIHOST_H
#define FTC_SEMIHOST_H

void sh_puts(const char* s);
/* "key=value\n" */
void sh_put_kv(const char* key, long value);
__attribute__((noreturn)) void sh_exit(int code);

#endif /* FTC_SEMIHOST_H */
