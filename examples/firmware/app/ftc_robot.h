/* Which generated/<robot>/ the firmware links, and the names it uses from it.
 *
 * Default: the ED-7220C.  For another robot build with
 *   -DFTC_ROBOT=<name> -DFTC_ROBOT_UC=<NAME> -DFTC_ROBOT_HEADER='"<name>.h"'
 * and -I generated/<name>.  Precision: -Dcasadi_real=float for a float build (every source
 * of the firmware and the library must see the same casadi_real; ftc.mk / ftc.cmake do it). */
#ifndef FTC_ROBOT_H
#define FTC_ROBOT_H

#ifndef FTC_ROBOT
#define FTC_ROBOT ed7220c
#define FTC_ROBOT_UC ED7220C
#define FTC_ROBOT_HEADER "ed7220c.h"
#endif

#include FTC_ROBOT_HEADER

#define FTC_CAT_(a, b) a ## b
#define FTC_CAT(a, b) FTC_CAT_(a, b)
/* FTC_FN(plant_step) -> ed7220c_plant_step; FTC_UC(_NQ) -> ED7220C_NQ */
#define FTC_FN(name) FTC_CAT(FTC_ROBOT, FTC_CAT(_, name))
#define FTC_UC(suffix) FTC_CAT(FTC_ROBOT_UC, suffix)
/* work sizes of one generated function: FTC_SZ(plant_step, W) -> ed7220c_plant_step_SZ_W */
#define FTC_SZ(name, kind) FTC_CAT(FTC_FN(name), FTC_CAT(_SZ_, kind))

#define FTC_NQ FTC_UC(_NQ)   /* joints */
#define FTC_NX FTC_UC(_NX)   /* plant state [q, qd, z] */

/* A constant of the build's precision: FTC_REAL(0.5) is a float in a float build. */
#define FTC_REAL(x) ((casadi_real)(x))
/* <math.h> function of the build's precision: FTC_MATHR(sin) is sinf in a float build
   (the same detection as the generated code's prelude). */
#define FTC_REAL_IS_float 1
#define FTC_REAL_IS_double 0
#if FTC_CAT(FTC_REAL_IS_, casadi_real)
#define FTC_REAL_FLOAT 1
#define FTC_MATHR(fn) fn ## f
#else
#define FTC_REAL_FLOAT 0
#define FTC_MATHR(fn) fn
#endif

#endif /* FTC_ROBOT_H */
