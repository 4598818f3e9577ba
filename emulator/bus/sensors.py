"""The sensor stage: what the truck's pressure, stroke, wheel-speed and acceleration sensors read
from the model state.

A named seam of the pipeline: readings leave here as physical values (gauge
kPa, mm) keyed by sensor name; the transmitter quantizes and clamps them as
the DBC says. Sensor faults (the fault issue) act on these readings.
"""

from __future__ import annotations

import numpy as np

from emulator.kernel import kernel
from emulator.model.coefficients import KV, K, vehicle_slot
from emulator.model.states import N_STATES, S
from emulator.model.units import KMH_PER_MPS
from emulator.model.wheels import vehicle_rates

#: Pressure sensors: name -> state.
PRESSURE_SENSORS: dict[str, S] = {
    "pk1": S.pk1,
    "pk2": S.pk2,
    "pk3": S.pk3,
    "pk4": S.pk4,
    "pz1": S.pz1,
    "pz2": S.pz2,
    "pz3": S.pz3,
    "p12": S.p12,
    "p22": S.p22,
    "p4": S.p4,
    "p2": S.p2,
    "pw": S.pw,
}
#: Stroke sensors: name -> state.
STROKE_SENSORS: dict[str, S] = {"x1": S.x1, "x2": S.x2, "x3": S.x3, "x4": S.x4}
#: Derived reading: the highest chamber pressure (J1939 B, brake application pressure).
APPLICATION = "application"
#: Wheel-speed sensors: name -> wheel state; they read w r [km/h] (docs/model.md, Sensors).
WHEEL_SENSORS: dict[str, S] = {"wfl": S.w1, "wfr": S.w2, "wrl": S.w3, "wrr": S.w4}
#: The longitudinal accelerometer [m/s^2]: dv/dt + g sin(theta) (gravity along a grade included).
ACCELERATION = "ax"
#: Every sensor of the sensor stage, in the order the recording, the signals and the faults use.
NAMES: tuple[str, ...] = (*PRESSURE_SENSORS, *STROKE_SENSORS, APPLICATION, *WHEEL_SENSORS, ACCELERATION)
RADIUS = vehicle_slot(KV.R)
#: The wheel states of WHEEL_SENSORS, in its order, for compiled code.
WHEEL_STATES = np.array([int(s) for s in WHEEL_SENSORS.values()], dtype=np.int64)
SIN_GRADE = vehicle_slot(KV.SIN_GRADE)
GRAVITY = vehicle_slot(KV.G)

Readings = dict[str, float]


def read(y: np.ndarray, c: np.ndarray) -> Readings:
    """Every sensor's reading for state ``y``: pressures gauge [kPa], strokes [mm]."""
    pa = c[K.PA]
    readings = {name: (y[s] - pa) / 1e3 for name, s in PRESSURE_SENSORS.items()}
    readings.update({name: y[s] * 1e3 for name, s in STROKE_SENSORS.items()})
    readings[APPLICATION] = max(readings["pk1"], readings["pk2"], readings["pk3"], readings["pk4"])
    readings.update(zip(WHEEL_SENSORS, wheel_speeds_kmh(y, c), strict=True))
    readings[ACCELERATION] = acceleration_mps2(y, c)
    return readings


def truth(y: np.ndarray, c: np.ndarray) -> dict[str, float]:
    """EMULATOR_TRUTH's signals: the vehicle's speed [km/h] and distance [m], and whether it stands
    (v = 0: the model holds a stopped vehicle exactly at rest). For test verdicts, never for control."""
    v = float(y[S.vx])
    stopped = 1.0 if v <= 0.0 else 0.0
    return {"VehicleSpeed": v * KMH_PER_MPS, "Distance": float(y[S.dist]), "Stopped": stopped}


@kernel
def positive_part(v: float) -> float:
    """max(0, v), as Python's max(0.0, v) takes it (0 for -0.0 and NaN)."""
    return v if v > 0.0 else 0.0


@kernel
def wheel_speeds_kmh(y: np.ndarray, c: np.ndarray) -> tuple[float, float, float, float]:
    """The wheel-speed sensors: w r [km/h] of fl, fr, rl, rr (never below 0: they count teeth).
    Compiled: the sensor stage and the offline closed loop (emulator.runner.abs_loop) share it."""
    r = c[RADIUS] * KMH_PER_MPS
    w = WHEEL_STATES
    return (
        positive_part(y[w[0]] * r),
        positive_part(y[w[1]] * r),
        positive_part(y[w[2]] * r),
        positive_part(y[w[3]] * r),
    )


def acceleration_mps2(y: np.ndarray, c: np.ndarray) -> float:
    """The longitudinal accelerometer [m/s^2]: -a + g sin(theta), a = -dv/dt the deceleration at
    state ``y`` (docs/model.md, Sensors)."""
    rates = np.zeros(N_STATES)
    vehicle_rates(y, c, rates)
    return float(rates[S.vx]) + c[GRAVITY] * c[SIN_GRADE]
