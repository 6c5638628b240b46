/* Calls one generated function `reps` times on varied inputs, for callgrind.
 * Build: cc -O2 -DFN=<robot>_forward_dynamics -DHEADER='"<robot>.h"' -I generated/<robot> ...
 * Instructions per call = (Ir(reps) - Ir(0)) / reps, so start-up and set-up cancel.
 * Inputs span 0.05 .. 2.25 (a non-trivial pose and speed): near-zero angles would take
 * libm's cheapest sin/cos path and undercount by ~5%. */
#include <stdlib.h>
#include HEADER

#define CAT2(a, b) a##b
#define CAT(a, b) CAT2(a, b)
#define SZ(what) CAT(FN, what)

int main(int argc, char** argv) {
  static casadi_real in[16][64];
  static casadi_real out[16][256];
  static casadi_int iw[SZ(_SZ_IW) + 1];
  static casadi_real w[SZ(_SZ_W) + 1];
  const casadi_real* arg[SZ(_SZ_ARG)];
  casadi_real* res[SZ(_SZ_RES)];
  long reps = argc > 1 ? atol(argv[1]) : 1000, k;
  int i, j;
  double sink = 0;
  for (i = 0; i < SZ(_SZ_ARG); ++i) arg[i] = in[i];
  for (i = 0; i < SZ(_SZ_RES); ++i) res[i] = out[i];
  for (i = 0; i < 16; ++i)
    for (j = 0; j < 64; ++j) in[i][j] = 0.1 * ((i * 7 + j * 13) % 23) + 0.05;
  in[2][0] = 0.001; /* a period, for step functions whose third input is dt */
  in[3][0] = 1.0;
  for (k = 0; k < reps; ++k) {
    in[0][k % 5] += 1e-7; /* vary the state so nothing is hoisted out of the loop */
    FN(arg, res, iw, w, 0);
    sink += out[0][0];
  }
  return sink == 12345.678;
}
