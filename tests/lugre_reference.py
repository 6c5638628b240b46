"""LuGre friction written out in numpy from the manifest's parameters: an implementation
independent of codegen/friction.py, for the tests to compare the generated C against."""
import numpy as np


def params(robot):
    fr = [j["friction"] for j in robot.manifest["joints"]]
    return {k: np.array([f[k] for f in fr]) for k in fr[0]}


def stribeck(p, v):
    return p["fc"] + (p["fs"] - p["fc"]) * np.exp(-np.abs(v / p["vs"]) ** p["stribeck_exponent"])


def lugre(p, v, z):
    """(z', F) of paper Eqs 3-5."""
    zdot = v - p["sigma0"] * np.abs(v) * z / stribeck(p, v)
    return zdot, p["sigma0"] * z + p["sigma1"] * zdot + p["sigma2"] * v
