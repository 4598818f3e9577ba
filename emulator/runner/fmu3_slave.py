"""The plant as an FMI 3.0 co-simulation slave (pythonfmu3): what ``emulator fmu --fmi 3`` packs.

The same variables and step as the FMI 2.0 slave (:mod:`.fmu_interface`), and the independent
variable ``time`` FMI 3.0 asks for. A refused step (not whole frames, an input the bus would
refuse) returns fmi3Error, its reason logged (docs/fmu.md).
"""

from __future__ import annotations

from types import SimpleNamespace

from pythonfmu3 import Float64, Fmi3Causality, Fmi3Slave, Fmi3Variability, Int32, String
from pythonfmu3.enums import Fmi3Status
from pythonfmu3.fmi3slave import Fmi3StepResult

from emulator.runner.fmu_interface import PlantModel

_TYPES = {"real": Float64, "integer": Int32, "string": String}
_ENUMS = SimpleNamespace(causality=Fmi3Causality, variability=Fmi3Variability)


class BrakePlantSlave3(PlantModel, Fmi3Slave):
    """The virtual air-brake ECU's plant: the dual-circuit air brake, the modulators and the vehicle."""

    author = "virtual air-brake ECU"
    description = "Truck dual-circuit air brake, ABS modulators and longitudinal vehicle (FMI 3.0 CS)"
    ERROR = Fmi3Status.error

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        self.start_values()
        self.time = 0.0
        self.register_variable(
            Float64("time", causality=Fmi3Causality.independent, variability=Fmi3Variability.continuous)
        )
        self.register_all(_TYPES, _ENUMS, Fmi3Variability.continuous)

    def do_step(self, current_time: float, step_size: float) -> Fmi3StepResult:
        reason = self.step(current_time, step_size)
        if reason is not None:
            self.log(reason, Fmi3Status.error)
            return Fmi3StepResult(status=Fmi3Status.error)
        self.time = current_time + step_size
        return Fmi3StepResult()
