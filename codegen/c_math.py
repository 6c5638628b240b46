"""The maths prelude of the generated C: <math.h>, and (placeholder) float-build mapping.

portable(c_code) may rewrite CasADi's maths calls so that a float build
(casadi_real = float) calls only float functions; prelude(prefix) is what the .c file
starts with.  For now: plain <math.h>, code unchanged.
"""
from __future__ import annotations


def prelude(prefix: str) -> str:
    return "#include <math.h>\n\n"


def portable(c_code: str) -> str:
    return c_code
