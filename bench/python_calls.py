"""Instructions of single calls from Python, ours and Pinocchio's, for callgrind (bench/run.py).

    python bench/python_calls.py FOLDER ROBOT_FILE KIND CALLS

Loads the generated FOLDER and builds Pinocchio's model of ROBOT_FILE (bench/peers.py), then
makes CALLS calls of KIND: none (an empty lambda: the loop itself), mass_matrix,
forward_dynamics (`robot.<kind>(...)`), crba or aba (`pinocchio.<kind>(model, data, ...)`).
Every kind does the same set-up, so (Ir(KIND, CALLS) - Ir(any, 0)) / CALLS less the `none`
figure is the instructions of one call, whatever the machine's load.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import ftc_core  # noqa: E402
from codegen.robot_description import load_robot  # noqa: E402
from peers import Pinocchio  # noqa: E402

KINDS = ("none", "mass_matrix", "forward_dynamics", "crba", "aba")


def main(folder: str, robot_file: str, kind: str, calls: int) -> None:
    robot = ftc_core.load(folder)
    pin = Pinocchio(load_robot(robot_file))
    n = robot.n
    q = (robot.limits.q_min + robot.limits.q_max) / 2 + 0.1
    qd, z = 0.3 * np.ones(n), 1e-4 * np.ones(n)
    tau = robot.gravity(q)
    model, data = pin.model, pin.data
    fn = {"none": lambda: None,
          "mass_matrix": lambda: robot.mass_matrix(q),
          "forward_dynamics": lambda: robot.forward_dynamics(q, qd, tau, z),
          "crba": lambda: pin.pin.crba(model, data, q),
          "aba": lambda: pin.pin.aba(model, data, q, qd, tau)}[kind]
    for _ in range(calls):
        fn()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]))
