"""Run i of a campaign, from (seed, i) alone.

Run i draws from its own stream:
    numpy.random.Generator(numpy.random.Philox(numpy.random.SeedSequence(seed, spawn_key=(i,))))
so a run does not depend on how many runs there are, on the batch it lands in, or on the
machine (Philox is a counter-based generator with a fixed, documented output; SeedSequence's
spawn key keeps the streams of different runs independent).  The draws, in this order:
 1. fault-free? (probability fault_free_fraction)
 2. the fault class (by weight), its joint and encoder (uniform over the campaign's lists),
    the onset (uniform in `onset`), the magnitude (uniform in its range; a random sign for
    signed classes) and each extra range (time constant, period, duty); a fault-free run draws
    them too and ignores them, so that the draws below come from the same stream position;
 3. the motion (by weight), then per joint its parameters (see _motion);
 4. the encoder-noise seed, an integer below 2**63, for the C loop;
 5. model error: per joint, mass, inertia and friction scales uniform in 1 +- the campaign's
    relative amounts (1 when the amount is 0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import fault_kinds
from ..faults import ACTUATOR, ActuatorFault
from ..sensor_faults import SENSOR, SensorFault
from ..trajectory import Hold, Sinusoid, Waypoints
from . import spec
from .spec import Campaign

RAMP_SPEED = 1.875    # max |s'(u)| of the quintic blend: a ramp over T adds <= 1.875 a / T to |qd|


def generator(seed: int, index: int) -> np.random.Generator:
    return np.random.Generator(np.random.Philox(np.random.SeedSequence(seed, spawn_key=(index,))))


@dataclass(frozen=True)
class RunSpec:
    index: int
    fault_free: bool
    fault_class: str | None       # spec.fault_classes() entry, None if fault-free
    joint: int | None
    encoder: str | None           # sensor classes only
    onset: float | None
    magnitude: float | None       # in the class's unit (actuator: N m after scaling by tau_max)
    extra: dict                   # time_constant / period / duty
    motion: str
    references: tuple             # one trajectory object per joint
    noise_seed: int
    mass_scale: tuple
    inertia_scale: tuple
    friction_scale: tuple

    def fault(self, campaign: Campaign):
        """The fault model object (ActuatorFault or SensorFault), None if fault-free."""
        if self.fault_free:
            return None
        kind = self.fault_class.split("_", 1)[1]
        if self.fault_class.startswith("actuator_"):
            return fault_kinds.build(ActuatorFault, ACTUATOR, joint=self.joint, kind=kind, t0=self.onset,
                                     magnitude=self.magnitude, **self.extra)
        return fault_kinds.build(SensorFault, SENSOR, joint=self.joint, encoder=self.encoder, kind=kind,
                                 t0=self.onset, magnitude=self.magnitude or 0.0, **self.extra)


def draw(campaign: Campaign, seed: int, index: int) -> RunSpec:
    rng = generator(seed, index)
    fault_free = bool(rng.random() < campaign.fault_free_fraction)
    classes = campaign.classes
    fault = {"fault_class": None, "joint": None, "encoder": None, "onset": None, "magnitude": None, "extra": {}}
    if classes:
        weights = np.array([c.weight for c in classes])
        cls = classes[int(rng.choice(len(classes), p=weights / weights.sum()))]
        joint = campaign.joints[int(rng.integers(len(campaign.joints)))]
        encoder = campaign.encoders[int(rng.integers(len(campaign.encoders)))]
        onset = float(rng.uniform(*campaign.onset))
        magnitude = float(rng.uniform(*cls.magnitude)) if cls.magnitude else None
        sign = -1.0 if rng.random() < 0.5 else 1.0
        extra = {key: float(rng.uniform(*r)) for key, r in sorted(cls.ranges.items())}
        if magnitude is not None:
            magnitude *= sign if cls.signed else 1.0
            if spec.magnitude_unit(cls.kind_class) == "tau_max":
                magnitude *= campaign.limits["tau_max"][joint]
        if not fault_free:
            fault = {"fault_class": cls.name, "joint": joint, "encoder": None if cls.actuator else encoder,
                     "onset": onset, "magnitude": magnitude, "extra": extra}
    names = list(campaign.motions)
    weights = np.array([campaign.motions[m]["weight"] for m in names])
    motion = names[int(rng.choice(len(names), p=weights / weights.sum()))]
    references = tuple(_motion(campaign, motion, j, rng) for j in range(len(campaign.joint_names)))
    noise_seed = int(rng.integers(2**63))
    scales = {key: tuple(float(s) for s in rng.uniform(1 - campaign.model_error[key], 1 + campaign.model_error[key],
                                                       len(campaign.joint_names)))
              for key in ("mass", "inertia", "friction")}
    return RunSpec(index=index, fault_free=fault_free, **fault, motion=motion, references=references,
                   noise_seed=noise_seed, mass_scale=scales["mass"], inertia_scale=scales["inertia"],
                   friction_scale=scales["friction"])


def _motion(campaign: Campaign, motion: str, j: int, rng: np.random.Generator):
    """Joint j's reference, inside the central `range` of its travel and below qd_max.

    hold: a random position.  sinusoid: a random centre, frequency and target peak speed
    (a fraction of qd_max); the amplitude gives that speed, faded in over `ramp`, and is cut
    to stay inside the range.  waypoints: from a random start, moves to random positions,
    each a minimum-jerk segment whose peak speed is a random fraction of qd_max, separated
    by random dwells, until the end of the run."""
    lo, hi = campaign.limits["q_min"][j], campaign.limits["q_max"][j]
    centre, half = (lo + hi) / 2, campaign.motion_range * (hi - lo) / 2
    lo, hi = centre - half, centre + half
    vmax = campaign.limits["qd_max"][j]
    settings = campaign.motions[motion]
    if motion == "hold":
        return Hold(float(rng.uniform(lo, hi)))
    if motion == "sinusoid":
        offset = float(rng.uniform(lo, hi))
        frequency = float(rng.uniform(*settings["frequency"]))
        speed = float(rng.uniform(*settings["speed"])) * vmax
        ramp = settings["ramp"]
        amplitude = speed / (2 * math.pi * frequency + RAMP_SPEED / ramp)
        amplitude = min(amplitude, offset - lo, hi - offset)
        return Sinusoid(offset, amplitude, frequency, float(rng.uniform(0, 2 * math.pi)), ramp)
    times, positions = [0.0], [float(rng.uniform(lo, hi))]
    while times[-1] < campaign.duration:
        dwell = float(rng.uniform(*settings["dwell"]))
        if dwell > 0:
            times.append(times[-1] + dwell)
            positions.append(positions[-1])
        target = float(rng.uniform(lo, hi))
        speed = float(rng.uniform(*settings["speed"])) * vmax
        span = max(RAMP_SPEED * abs(target - positions[-1]) / speed, 0.05)
        times.append(times[-1] + span)
        positions.append(target)
    return Waypoints(tuple(times), tuple(positions))


def reference_params(ref) -> dict:
    """A trajectory object's parameters, for the results table."""
    return {"type": type(ref).__name__, **{k: (list(v) if isinstance(v, tuple) else v)
                                           for k, v in ref.__dict__.items()}}
