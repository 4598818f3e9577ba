"""A driver who steers: pure pursuit on a path (docs/model.md, A driver who steers [P-8]).

Lane-keeping verdicts need a driver who corrects, as the regulation's driver does. This one is a
client-side model like the reference ABS: it lives with the testers, and the plant never depends
on it. Each frame it looks at where the truck is (the truth: X, Y, heading, speed), aims at the
point of its path a preview distance l_d = max(l_min, v T_p) ahead of the rear axle, and turns the
steering wheel toward delta_sw = i_s atan(2 L sin(eta) / l_d) (eta: the angle from the heading to
that point) through a first-order lag and a rate limit.

Paths (:func:`path`): ``straight`` (Y = 0), ``circle:R`` (radius R [m], to the left for R > 0,
starting at the origin along X) and ``lane-change`` (ISO 3888-2's obstacle-avoidance lane change
as a smooth curve through the centres of its gates: :data:`LANE_CHANGE`).
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass, field

import numpy as np

from emulator.inputs import steering
from emulator.inputs.profile import ACCEL_FULL_PCT
from emulator.kernel import kernel
from emulator.model.parameters import ParameterSet
from emulator.model.states import S

#: Points of a path, along it [m].
PATH_SPACING_M = 0.5


@dataclass(frozen=True)
class DriverSettings:
    """The driver's constants [P-8]."""

    preview_s: float = 1.0  # T_p [s]
    preview_min_m: float = 5.0  # l_min [m]
    lag_s: float = 0.15  # the hands' first-order lag [s]
    rate_deg_s: float = 500.0  # the fastest the hands turn the wheel [deg/s]
    max_deg: float = 900.0  # the steering wheel's travel either way [deg]
    hold_kp_pct: float = 60.0  # the speed hold's PI [P-9]: accelerator per speed error [% per m/s]
    hold_ki_pct_s: float = 6.0  # ... and its integral's rate [% per m/s per s]

    def as_array(self, wheelbase_m: float, l_r_m: float, ratio: float, closed: bool) -> np.ndarray:
        """The settings and the vehicle's geometry as the compiled step reads them (DS_* slots)."""
        return np.array([*astuple(self), wheelbase_m, l_r_m, ratio, 1.0 if closed else 0.0], dtype=np.float64)


DS_PREVIEW, DS_PREVIEW_MIN, DS_LAG, DS_RATE, DS_MAX, DS_KP, DS_KI, DS_L, DS_LR, DS_RATIO, DS_CLOSED = range(
    11
)
#: The driver's state: the steering-wheel angle [rad], the index of the path point it is past, and
#: the speed hold's integral [%].
DX_SW, DX_INDEX, DX_HOLD = 0, 1, 2

#: ISO 3888-2 (obstacle avoidance), its sections along X [m] after a run-up of ``RUN_UP_M``: the
#: entry lane, the lateral offset, the side lane, the offset back, the exit lane; the side lane's
#: offset is the vehicle's width plus 1 m (a truck of 2.55 m).
RUN_UP_M = 30.0
LANE_CHANGE = {
    "entry_m": 12.0,
    "out_m": 13.5,
    "side_m": 11.0,
    "back_m": 12.5,
    "exit_m": 12.0,
    "offset_m": 3.55,
}


def path(spec: str, length_m: float) -> tuple[np.ndarray, bool]:
    """The points (X, Y) of the path ``spec`` [m], every :data:`PATH_SPACING_M`, at least
    ``length_m`` long (a circle: one lap, closed); and whether it is closed."""
    if spec == "straight":
        n = max(2, math.ceil(length_m / PATH_SPACING_M) + 2)
        x = np.arange(n) * PATH_SPACING_M
        return np.column_stack([x, np.zeros(n)]), False
    if spec.startswith("circle:"):
        radius = float(spec.partition(":")[2])
        n = max(16, math.ceil(2 * math.pi * abs(radius) / PATH_SPACING_M))
        theta = np.arange(n) * (2 * math.pi / n)
        sign = 1.0 if radius > 0 else -1.0
        r = abs(radius)
        return np.column_stack([r * np.sin(theta), sign * r * (1.0 - np.cos(theta))]), True
    if spec == "lane-change":
        lc = LANE_CHANGE
        x1 = RUN_UP_M + lc["entry_m"]
        x2 = x1 + lc["out_m"]
        x3 = x2 + lc["side_m"]
        x4 = x3 + lc["back_m"]
        n = max(2, math.ceil(max(length_m, x4 + lc["exit_m"]) / PATH_SPACING_M) + 2)
        x = np.arange(n) * PATH_SPACING_M
        up = np.clip((x - x1) / (x2 - x1), 0.0, 1.0)
        down = np.clip((x - x3) / (x4 - x3), 0.0, 1.0)
        y = lc["offset_m"] * 0.5 * ((1.0 - np.cos(math.pi * up)) - (1.0 - np.cos(math.pi * down)))
        return np.column_stack([x, y]), False
    raise ValueError(f"driver path {spec!r}: expected straight, circle:R (R in m) or lane-change")


@kernel
def driver_step(x, s, points, y, frame_s: float) -> float:
    """One frame of the driver at state ``y`` (the truth): moves its steering wheel (``x``, in place)
    and returns the front wheels' steer angle for the next frame [rad] (docs/model.md, [P-8])."""
    n = points.shape[0]
    closed = s[DS_CLOSED] != 0.0
    psi = y[S.psi]
    cp, sp = math.cos(psi), math.sin(psi)
    l_r = s[DS_LR]
    xr, yr = y[S.X] - l_r * cp, y[S.Y] - l_r * sp  # the rear axle
    v = math.sqrt(y[S.vx] * y[S.vx] + y[S.vy] * y[S.vy])
    preview = max(s[DS_PREVIEW_MIN], v * s[DS_PREVIEW])
    # the nearest point ahead of the one passed last (a window: a closed path does not jump laps)
    i0 = int(x[DX_INDEX])
    best, best_d = i0, math.inf
    for k in range(200):
        i = i0 + k
        if i >= n:
            if not closed:
                break
            i -= n
        dx, dy = points[i, 0] - xr, points[i, 1] - yr
        d = dx * dx + dy * dy
        if d < best_d:
            best, best_d = i, d
    x[DX_INDEX] = best
    # from there, the first point at least the preview distance away
    tx, ty = points[best, 0], points[best, 1]
    for k in range(n):
        i = best + k
        if i >= n:
            if not closed:
                tx, ty = points[n - 1, 0], points[n - 1, 1]
                break
            i -= n
        tx, ty = points[i, 0], points[i, 1]
        if (tx - xr) * (tx - xr) + (ty - yr) * (ty - yr) >= preview * preview:
            break
    dx, dy = tx - xr, ty - yr
    eta = math.atan2(-sp * dx + cp * dy, cp * dx + sp * dy)
    target = s[DS_RATIO] * math.atan(2.0 * s[DS_L] * math.sin(eta) / preview)
    limit = math.radians(s[DS_MAX])
    target = min(max(target, -limit), limit)
    sw = x[DX_SW]
    move = (target - sw) * (1.0 - math.exp(-frame_s / s[DS_LAG]))
    most = math.radians(s[DS_RATE]) * frame_s
    sw += min(max(move, -most), most)
    x[DX_SW] = sw
    return sw / s[DS_RATIO]


@kernel
def hold_step(x, s, v_mps: float, target_mps: float, braking: bool, frame_s: float) -> float:
    """The speed hold [P-9]: the accelerator [%] for the next frame from the speed ``v_mps`` and the
    set point ``target_mps``, a PI on the error with its integral (``x``, in place); the integral
    stands while the pedal's travel cuts the output off in the error's direction (anti-windup: a
    long drive-off at full pedal would wind it up and overshoot the set point by kilometres an hour);
    0 while the pedal brakes (the integral held)."""
    if braking:
        return 0.0
    error = target_mps - v_mps
    u = s[DS_KP] * error + x[DX_HOLD]
    if not ((u >= ACCEL_FULL_PCT and error > 0.0) or (u <= 0.0 and error < 0.0)):
        x[DX_HOLD] = min(max(x[DX_HOLD] + s[DS_KI] * error * frame_s, 0.0), ACCEL_FULL_PCT)
    return min(max(s[DS_KP] * error + x[DX_HOLD], 0.0), ACCEL_FULL_PCT)


@dataclass
class Driver:
    """The driver on path ``spec`` for a vehicle of wheelbase ``wheelbase_m``, rear axle ``l_r_m``
    behind the centre of gravity and steering ratio ``ratio``; ``length_m``: how far the run may go."""

    spec: str
    wheelbase_m: float
    l_r_m: float
    ratio: float
    length_m: float = 1000.0
    settings: DriverSettings = field(default_factory=DriverSettings)

    def __post_init__(self) -> None:
        self.points, closed = path(self.spec, self.length_m)
        self.settings_array = self.settings.as_array(self.wheelbase_m, self.l_r_m, self.ratio, closed)
        self.state = np.zeros(3)

    def step(self, y: np.ndarray, frame_s: float) -> float:
        """The steer angle [rad] for the next frame, from the state at this frame's end."""
        return driver_step(self.state, self.settings_array, self.points, y, frame_s)

    @property
    def steering_wheel_deg(self) -> float:
        return math.degrees(self.state[DX_SW])


def driver_for(spec: str, vehicle: ParameterSet, length_m: float) -> Driver:
    """The driver of ``--driver spec`` for ``vehicle``, on a path at least ``length_m`` long; a
    circle smaller than the truck can turn is refused."""
    if spec.startswith("circle:"):
        text = spec.partition(":")[2]
        try:
            radius = float(text)
        except ValueError:
            raise ValueError(f"--driver {spec!r}: the radius {text!r} is not a number of metres") from None
        least = steering.min_turning_radius_m(vehicle)
        if not math.isfinite(radius) or abs(radius) < least:
            raise ValueError(
                f"--driver {spec!r}: a radius of {abs(radius):g} m is below {vehicle.name}'s minimum "
                f"turning radius, {least:.2f} m (full lock, {steering.MAX_ANGLE_DEG:g} deg at the wheel)"
            )
    length, l_f = vehicle.si("vehicle.L"), vehicle.si("vehicle.l_f")
    return Driver(spec, length, length - l_f, vehicle.si("steering.ratio"), length_m)
