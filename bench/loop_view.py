"""A robot seen through its one-call C loops: how the bench times and marks the C call that
`simulate(...)` and `simulate_ftc(...)` make, without touching the robot."""
from __future__ import annotations

from ftc_core.robot import Robot


class LoopView(Robot):
    """The robot as the simulations see it, with each one-call C loop (closed_loop, ftc_loop)
    made through `around(c_call, io)`, which must call c_call(io) and return its status.

    It shares the robot's state (library, work buffers, functions) instead of loading it again,
    and its attributes are looked up as on the robot itself, so that callgrind counts no extra
    Python around the simulations (bench/whole_runs.py)."""

    def __init__(self, robot: Robot, around):           # not Robot.__init__: nothing is reloaded
        self.__dict__.update(vars(robot))
        self.robot, self.around = robot, around

    def closed_loop(self, io) -> int:
        return self.around(self.robot.closed_loop, io)

    def ftc_loop(self, io) -> int:
        return self.around(self.robot.ftc_loop, io)
