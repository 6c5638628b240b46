"""The references' speed peaks (ftc_core.trajectory speed_peaks), which the scenario loader checks
besides the ticks: a move shorter than a tick peaks between two of them."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ftc_core.trajectory import Hold, Sinusoid, SmoothMove, Waypoints


@pytest.mark.parametrize("ref", [
    SmoothMove(0.2, -0.6, 1.0, 0.001),
    SmoothMove(0.0, 1.0, 2.5, 3.0),
    Waypoints((0.0, 1.0, 1.001, 4.0), (0.0, 0.5, -0.5, 0.0)),
    Sinusoid(0.1, 0.001, 500.0, phase=math.pi / 2),
    Sinusoid(0.0, 0.2, 0.3, phase=0.4, ramp=1.0),
])
def test_the_speed_peaks_are_the_largest_speed(ref):
    """(a sinusoid's after its ramp: within the ramp the loader samples it at the ticks)"""
    peak = np.abs(ref.evaluate(np.array(ref.speed_peaks()))[1]).max()
    fine = np.linspace(getattr(ref, "ramp", -1.0), 6.0, 2_000_001)
    top = np.abs(ref.evaluate(fine)[1]).max()
    assert top * (1 - 1e-12) <= peak <= top * (1 + 1e-4)


def test_a_minimum_jerk_segment_peaks_at_its_middle_at_1_875_d_over_t():
    move = SmoothMove(0.2, -0.6, 1.0, 0.001)
    assert move.speed_peaks() == (1.0005,)
    assert move.evaluate(np.array(move.speed_peaks()))[1][0] == pytest.approx(-1.875 * 0.8 / 0.001)
    steps = Waypoints((0.0, 1.0, 1.001), (0.0, 0.5, -0.5))
    assert steps.speed_peaks() == pytest.approx((0.5, 1.0005))
    assert np.abs(steps.evaluate(np.array(steps.speed_peaks()))[1]) == pytest.approx([0.9375, 1875.0])
    assert Hold(0.3).speed_peaks() == () and Sinusoid(0.0, 0.2, 0.0).speed_peaks() == ()
