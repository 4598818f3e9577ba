"""The steering wheel as an input: a profile of its angle [deg] over time, checked and sampled.

A steering profile is a :class:`emulator.inputs.profile.Profile` of the steering-wheel angle
(positive to the left), linear between breakpoints. What no driver and no steering robot does is
refused by name: an angle beyond :data:`MAX_ANGLE_DEG` (2.5 turns either way, the steering box's
stop on a truck) or a rate above :data:`MAX_RATE_DEG_S` between two breakpoints (a step is an
infinite rate). The road wheels follow at delta = delta_sw / i_s [P-3].
"""

from __future__ import annotations

import math

import numpy as np

from emulator.inputs import profile
from emulator.inputs.profile import Profile, ProfileError
from emulator.model.parameters import ParameterSet

#: The steering wheel's travel either way [deg].
MAX_ANGLE_DEG = 900.0
#: The fastest a steering robot turns the wheel [deg/s] (ISO 19365's sine-with-dwell needs 270 deg in
#: about 0.36 s, 750 deg/s at the sine's steepest).
MAX_RATE_DEG_S = 1000.0


def parse(text: str, option: str = "--steer") -> Profile:
    """The steering profile ``"t:deg,t:deg,..."`` of ``option``, checked (see the module)."""
    prof = profile.parse(text, option=option, low=-MAX_ANGLE_DEG, high=MAX_ANGLE_DEG, unit="deg")
    check_rates(prof, option)
    return prof


def check_rates(prof: Profile, option: str) -> None:
    """Refuse a profile whose angle changes faster than :data:`MAX_RATE_DEG_S` between breakpoints."""
    pairs = zip(prof.times, prof.values, prof.times[1:], prof.values[1:], strict=False)
    for k, (t0, v0, t1, v1) in enumerate(pairs, start=2):
        if v1 == v0:
            continue
        rate = math.inf if t1 == t0 else abs(v1 - v0) / (t1 - t0)
        if rate > MAX_RATE_DEG_S:
            raise ProfileError(
                f"{option}: breakpoint {k} ({t1:g} s: {v1:g} deg) turns the wheel at "
                f"{'a step' if math.isinf(rate) else f'{rate:g} deg/s'} from {v0:g} deg; at most "
                f"{MAX_RATE_DEG_S:g} deg/s"
            )


def road_wheel_rows(prof: Profile, ratio: float, frame_s: float):
    """``rows(a, b)``: the front wheels' steer angle [rad] of frames a..b-1, sampled at each frame's
    start from ``prof`` [deg at the steering wheel] over the steering ratio ``ratio``."""

    def rows(start: int, stop: int) -> np.ndarray:
        return np.radians(prof.rows(start, stop, frame_s)) / ratio

    return rows


def min_turning_radius_m(vehicle: ParameterSet) -> float:
    """The smallest circle the centre of gravity of ``vehicle`` can follow at walking pace [m]: the
    kinematic radius at full lock (:data:`MAX_ANGLE_DEG` at the wheel, [P-3])."""
    length, l_f = vehicle.si("vehicle.L"), vehicle.si("vehicle.l_f")
    lock = math.radians(MAX_ANGLE_DEG) / vehicle.si("steering.ratio")
    rear = length / math.tan(lock)  # the rear axle's radius
    return math.hypot(rear, length - l_f)
