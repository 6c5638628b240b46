"""ftc_core: simulate and analyse a robot through its generated C (no SymPy, no CasADi)."""
from .build import BuildError
from .robot import Robot, load

__all__ = ["BuildError", "Robot", "load"]
