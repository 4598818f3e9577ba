"""The sensor stage: what the truck's pressure and stroke sensors read from the model state.

A named seam of the pipeline: readings leave here as physical values (gauge
kPa, mm) keyed by sensor name; the transmitter quantizes and clamps them as
the DBC says. Sensor faults (the fault issue) act on these readings.
"""

from __future__ import annotations

import numpy as np

from emulator.model.coefficients import K
from emulator.model.states import S

#: Pressure sensors: name -> state.
PRESSURE_SENSORS: dict[str, S] = {
    "pk1": S.pk1, "pk2": S.pk2, "pk3": S.pk3, "pk4": S.pk4,
    "pz1": S.pz1, "pz2": S.pz2, "pz3": S.pz3,
    "p12": S.p12, "p22": S.p22, "p4": S.p4, "p2": S.p2, "pw": S.pw,
}  # fmt: skip
#: Stroke sensors: name -> state.
STROKE_SENSORS: dict[str, S] = {"x1": S.x1, "x2": S.x2, "x3": S.x3, "x4": S.x4}
#: Derived reading: the highest chamber pressure (J1939 B, brake application pressure).
APPLICATION = "application"
#: Every sensor of the sensor stage, in the order the recording, the signals and the faults use.
NAMES: tuple[str, ...] = (*PRESSURE_SENSORS, *STROKE_SENSORS, APPLICATION)

Readings = dict[str, float]


def read(y: np.ndarray, c: np.ndarray) -> Readings:
    """Every sensor's reading for state ``y``: pressures gauge [kPa], strokes [mm]."""
    pa = c[K.PA]
    readings = {name: (y[s] - pa) / 1e3 for name, s in PRESSURE_SENSORS.items()}
    readings.update({name: y[s] * 1e3 for name, s in STROKE_SENSORS.items()})
    readings[APPLICATION] = max(readings["pk1"], readings["pk2"], readings["pk3"], readings["pk4"])
    return readings
