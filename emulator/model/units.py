"""Units accepted in parameter files and overrides, by dimension.

A parameter declares its dimension; its file may give it in any unit of that
dimension. Values are converted to SI on load. There are no offset units
(temperatures are in kelvin), so every conversion is one factor.
"""

from __future__ import annotations

import math

#: One pound-force per square inch [Pa]: 0.45359237 kg x 9.80665 m/s^2 / (0.0254 m)^2 (FMVSS 121 is
#: written in psi).
PSI_PA = 0.45359237 * 9.80665 / 0.0254**2
#: km/h in one m/s.
KMH_PER_MPS = 3.6
#: Revolutions a minute per rad/s.
RPM_PER_RAD_S = 30.0 / math.pi

# dimension -> {unit spelling: factor to SI}
UNITS: dict[str, dict[str, float]] = {
    "1": {"1": 1.0, "-": 1.0},
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "ft": 0.3048},  # FMVSS 121 gives distances in feet
    "volume": {
        "m^3": 1.0,
        "L": 1e-3,
        "l": 1e-3,
        "dm^3": 1e-3,
        "cm^3": 1e-6,
        "mm^3": 1e-9,
    },
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "psi": PSI_PA},
    "force": {"N": 1.0, "kN": 1e3},
    "stiffness": {"N/m": 1.0, "N/mm": 1e3},
    "damping": {"N s/m": 1.0, "N*s/m": 1.0},
    "mass": {"kg": 1.0, "g": 1e-3},
    "temperature": {"K": 1.0},
    "gas_constant": {"J/(kg K)": 1.0, "J/(kg*K)": 1.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "area": {"m^2": 1.0, "cm^2": 1e-4},
    "density": {"kg/m^3": 1.0},
    "acceleration": {"m/s^2": 1.0},
    "velocity": {"m/s": 1.0, "km/h": 1.0 / 3.6},
    "angular_velocity": {"rad/s": 1.0, "deg/s": 3.141592653589793 / 180.0, "rpm": 3.141592653589793 / 30.0},
    "torque": {"N m": 1.0, "N*m": 1.0, "kN m": 1e3},
    "volume_flow": {"m^3/s": 1.0, "L/min": 1e-3 / 60.0, "l/min": 1e-3 / 60.0},
    "per_angle": {"1/rad": 1.0, "1/deg": 180.0 / 3.141592653589793},  # cornering stiffness per load
    "angle_per_acceleration": {"rad/(m/s^2)": 1.0, "deg/(m/s^2)": 3.141592653589793 / 180.0},
    "inertia": {"kg m^2": 1.0, "kg*m^2": 1.0},
    "torque_per_pressure": {"N m/kPa": 1e-3, "N*m/kPa": 1e-3, "N m/Pa": 1.0, "N m/bar": 1e-5},
}


class UnitError(ValueError):
    """A unit that is unknown or of the wrong dimension."""


def to_si(value: float, unit: str, dimension: str) -> float:
    """Convert ``value`` given in ``unit`` to SI, checking the dimension.

    >>> to_si(5.0, "mm", "length")
    0.005
    """
    table = UNITS[dimension]
    if unit in table:
        return value * table[unit]
    for other, units in UNITS.items():
        if unit in units:
            raise UnitError(
                f"unit {unit!r} is a {other} unit, expected a {dimension} unit ({', '.join(table)})"
            )
    raise UnitError(f"unknown unit {unit!r}, expected one of {', '.join(table)}")


def from_si(value_si: float, unit: str, dimension: str) -> float:
    """Inverse of :func:`to_si`."""
    return value_si / UNITS[dimension][unit]
