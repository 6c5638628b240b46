"""The maths prelude of the generated C, and the rewrite that makes a float build pure float.

The build picks the precision with CasADi's own macro, the same one `<robot>.h` reads, so a
firmware's sources and the library cannot disagree:

    cc -c <robot>.c                         double (the default)
    cc -c <robot>.c -Dcasadi_real=float     float: every maths call is the float function
                                            (sinf, cosf, expf, fabsf, ...) and every constant
                                            a float literal, so nothing is promoted to double

portable(c_code) rewrites CasADi's code text.  It leaves comments, strings and preprocessor
lines alone and rewrites only
  - calls of C99 <math.h> functions, `sin(x)` -> `FTC_SIN(x)`, and
  - floating literals, `2.` -> `FTC_R(2.)`, `-4.0899999999999999e-03` -> `-FTC_R(0.00409)`,
and prelude(prefix, code) defines those macros (those `code` uses; all of them without code).
CasADi prints every literal with 17 significant digits; shortest() spells it with the fewest
that read back as the same double and, checked exactly, round to the same float, so the
constants are CasADi's in either build (and the text is shorter: 5.9 KiB of the 7-DoF Panda's).
In a double build `FTC_SIN(x)` is `sin(x)` and `FTC_R(x)` is `x`: after preprocessing the code
is what CasADi wrote, constant for constant, so the double build compiles to the same
instructions as before.  In a float build `FTC_SIN(x)` is `sinf(x)` and `FTC_R(x)` pastes the
`f` suffix, so constants are rounded once, from decimal to float.  The prelude includes
<math.h> and nothing else.
"""
from __future__ import annotations

import re
from fractions import Fraction

import numpy as np

# C99 <math.h> functions of one precision-generic name: name -> number of arguments.  CasADi
# emits a subset (sin cos tan asin acos atan atan2 sinh cosh tanh asinh acosh atanh exp expm1
# log log1p sqrt cbrt pow fabs floor ceil fmod fmin fmax erf copysign hypot ...); the rest
# are here so that code written later cannot slip a double call through.
MATH_FUNCTIONS = {  # name: arity (documentation only)
    "sin": 1, "cos": 1, "tan": 1, "asin": 1, "acos": 1, "atan": 1, "atan2": 2,
    "sinh": 1, "cosh": 1, "tanh": 1, "asinh": 1, "acosh": 1, "atanh": 1,
    "exp": 1, "exp2": 1, "expm1": 1, "log": 1, "log2": 1, "log10": 1, "log1p": 1,
    "sqrt": 1, "cbrt": 1, "hypot": 2, "pow": 2,
    "fabs": 1, "floor": 1, "ceil": 1, "round": 1, "trunc": 1, "rint": 1, "nearbyint": 1,
    "fmod": 2, "remainder": 2, "fmin": 2, "fmax": 2, "fdim": 2, "copysign": 2,
    "erf": 1, "erfc": 1, "tgamma": 1, "lgamma": 1,
}

_CALL = "|".join(sorted(MATH_FUNCTIONS, key=lambda s: (-len(s), s)))
_EXP = r"(?:[eE][+-]?\d+)"
_TOKENS = re.compile(
    r"(?P<keep>/\*.*?\*/"                              # block comment
    r"|//[^\n]*"                                       # line comment
    r'|"(?:\\.|[^"\\\n])*"'                            # string literal
    r"|'(?:\\.|[^'\\\n])*'"                            # character literal
    r"|^[ \t]*\#[^\n]*(?:\\\n[^\n]*)*)"                # preprocessor line (with continuations)
    r"|(?P<number>(?<![\w.])(?:\d+\.\d*" + _EXP + r"?|\.\d+" + _EXP + r"?|\d+" + _EXP + r")(?![\w.]))"
    r"|(?P<call>(?<![\w.])(?<!->)(?:" + _CALL + r")(?=\s*\())",
    re.S | re.M)


def macro(name: str) -> str:
    """The prelude's macro for <math.h> function `name`: sin -> FTC_SIN."""
    return "FTC_" + name.upper()


def prelude(prefix: str, code: str | None = None) -> str:
    """The includes and macros ahead of `code`, a translation unit rewritten by portable()."""
    lines = [
        "#include <math.h>",
        "",
        "/* ftc maths prelude (codegen/c_math.py).  Precision follows casadi_real, the macro",
        f" * {prefix}.h reads too: build with -Dcasadi_real=float for a float build, in which every",
        " * maths call is the float function (sinf, ...) and every constant a float literal, so",
        " * nothing is promoted to double (-Wdouble-promotion clean).  Without it (double) the",
        " * macros give back exactly the calls and constants CasADi wrote. */",
        "#ifndef casadi_real",
        "#define casadi_real double",
        "#endif",
        "#define FTC_CAT_(a, b) a ## b",
        "#define FTC_CAT(a, b) FTC_CAT_(a, b)",
        "#define FTC_REAL_IS_float 1",
        "#define FTC_REAL_IS_double 0",
        "#if FTC_CAT(FTC_REAL_IS_, casadi_real)",
        "#define FTC_REAL_FLOAT 1",
        "#define FTC_R(x) x ## f       /* 2. -> 2.f */",
        "#define FTC_MATH(fn) fn ## f  /* sin -> sinf */",
        "#else",
        "#define FTC_REAL_FLOAT 0",
        "#define FTC_R(x) x",
        "#define FTC_MATH(fn) fn",
        "/* any other casadi_real must be double-sized: a float spelt otherwise would get double maths */",
        f"typedef char {prefix}_casadi_real_is_float_or_double[sizeof(casadi_real) == sizeof(double) ? 1 : -1];",
        "#endif",
    ]
    lines += [f"#define {macro(f)} FTC_MATH({f})" for f in MATH_FUNCTIONS
              if code is None or f"{macro(f)}(" in code]
    return "\n".join(lines) + "\n\n"


def _binary32(literal: str) -> np.float32:
    """The float nearest the decimal `literal` (ties to even), as a C compiler reads `literalf`:
    exactly, not through the double, which could round twice."""
    exact = Fraction(literal)
    near = np.float32(float(exact))
    candidates = (near, np.nextafter(near, np.float32(-np.inf)), np.nextafter(near, np.float32(np.inf)))
    return min(candidates, key=lambda c: (abs(Fraction(float(c)) - exact), int(np.array(c).view(np.uint32)) & 1))


def shortest(literal: str) -> str:
    """A C floating literal in the fewest characters that read back as the same double and the
    same float: `5.0000000000000000e-01` -> `0.5`, `2.` stays.  Where the shortest double's
    decimal rounds to another float than CasADi's (it can, next to a float's midpoint), the
    literal stays as CasADi wrote it."""
    short = repr(float(literal))
    if len(short) >= len(literal) or _binary32(short) != _binary32(literal):
        return literal
    return short


def _rewrite(match: re.Match) -> str:
    if match.group("number"):
        return f"FTC_R({shortest(match.group('number'))})"
    if match.group("call"):
        return macro(match.group("call"))
    return match.group(0)


def portable(c_code: str) -> str:
    """CasADi's C with maths calls and floating literals routed through the prelude's macros."""
    return _TOKENS.sub(_rewrite, c_code)
