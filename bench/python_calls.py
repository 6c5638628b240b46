"""Instructions of single calls from Python, ours and Pinocchio's, for callgrind (bench/run.py).

    valgrind --tool=callgrind --dump-before=getppid python bench/python_calls.py FOLDER ROBOT_FILE CALLS

Loads the generated FOLDER and builds Pinocchio's model of ROBOT_FILE (bench/peers.py), then
for each kind of KINDS in order makes CALLS calls of it: none (an empty lambda: the loop
itself), mass_matrix, forward_dynamics (`robot.<kind>(...)`), crba, aba
(`pinocchio.<kind>(model, data, ...)`), and mass_matrix_batch, forward_dynamics_batch: one
batch call over CALLS points (per point, the cost of the C).  os.getppid() marks the start and
the end of each kind's calls, so that callgrind dumps one file per kind: kind i is dump 2i + 2
(dump 1 is the set-up, the other odd ones the first call of each kind, left out).  Dump / CALLS
less the `none` figure is the instructions of one call, whatever the machine's load.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import ftc_core  # noqa: E402
from codegen.robot_description import load_robot  # noqa: E402
from peers import Pinocchio  # noqa: E402

KINDS = ("none", "mass_matrix", "forward_dynamics", "crba", "aba", "mass_matrix_batch", "forward_dynamics_batch")
BATCHES = {"mass_matrix_batch", "forward_dynamics_batch"}   # one call over CALLS points


def main(folder: str, robot_file: str, calls: int) -> None:
    robot = ftc_core.load(folder)
    pin = Pinocchio(load_robot(robot_file))
    n = robot.n
    q = (robot.limits.q_min + robot.limits.q_max) / 2 + 0.1
    qd, z = 0.3 * np.ones(n), 1e-4 * np.ones(robot.nz)
    tau = robot.gravity(q)
    model, data = pin.model, pin.data
    crba, aba = pin.pin.crba, pin.pin.aba
    Q, V, T, Z = (np.tile(v, (calls, 1)) for v in (q, qd, tau, z))
    fns = {"none": lambda: None,
           "mass_matrix": lambda: robot.mass_matrix(q),
           "forward_dynamics": lambda: robot.forward_dynamics(q, qd, tau, z),
           "crba": lambda: crba(model, data, q),
           "aba": lambda: aba(model, data, q, qd, tau),
           "mass_matrix_batch": lambda: robot.mass_matrix(Q),
           "forward_dynamics_batch": lambda: robot.forward_dynamics(Q, V, T, Z)}
    mark = os.getppid
    for kind in KINDS:
        fn = fns[kind]
        fn()                        # first call outside the count (lazy set-up)
        mark()
        for _ in range(1 if kind in BATCHES else calls):
            fn()
        mark()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
