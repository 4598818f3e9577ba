"""What a run's vehicle is: the set, the road under each side, the grade and the initial speed."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from emulator.model import coefficients
from emulator.model.parameters import ParameterSet
from emulator.model.units import KMH_PER_MPS
from emulator.vehicle.parameters import Road, load_vehicle, road


@dataclass(frozen=True)
class VehicleSetup:
    """The vehicle around the brake (docs/model.md, Vehicle); the default stands on a dry road."""

    vehicle: ParameterSet = field(default_factory=load_vehicle)
    road: Road = field(default_factory=road)
    grade_pct: float = 0.0  # uphill positive [%]
    v0_kmh: float = 0.0
    #: The engine runs (docs/model.md, The drive): an accelerator drives the rear wheels. Off, the
    #: drive's states stay 0 (Rule 3).
    engine: bool = False

    def __post_init__(self) -> None:
        if not (0.0 <= self.v0_kmh <= 250.0):
            raise ValueError(f"initial speed {self.v0_kmh:g} km/h: expected 0 to 250 km/h")
        if not (-30.0 <= self.grade_pct <= 30.0):
            raise ValueError(f"grade {self.grade_pct:g} %: expected -30 to 30 %")

    @property
    def v0_mps(self) -> float:
        return self.v0_kmh * (1.0 / KMH_PER_MPS)  # as it always was: bit for bit the same speed

    def coefficients(self, params: ParameterSet) -> np.ndarray:
        """The coefficient vector of the brake ``params`` with this vehicle."""
        c = coefficients.build(params, self.vehicle, self.road, self.grade_pct)
        if self.engine:
            c[coefficients.vehicle_slot(coefficients.KV.ENGINE)] = 1.0
        return c
