"""The plant as an FMI 2.0 co-simulation slave (pythonfmu): what ``emulator fmu`` packs.

The variables and the step are :mod:`.fmu_interface`'s. The communication step must be a whole
number of the DBC's frames (10 ms): any other is refused, its reason logged with status fmi2Error,
as is an input the bus would refuse. pythonfmu 0.7 returns the refusal as fmi2Discard
(:meth:`BrakePlantSlave._refuse`). The FMU runs where Python and this package are installed
(docs/fmu.md).
"""

from __future__ import annotations

from types import SimpleNamespace
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from emulator.runner.fmu_interface import PlantModel

_TYPES = {"real": Real, "integer": Integer, "string": String}
_ENUMS = SimpleNamespace(causality=Fmi2Causality, variability=Fmi2Variability)


class BrakePlantSlave(PlantModel, Fmi2Slave):
    """The virtual air-brake ECU's plant: the dual-circuit air brake, the modulators and the vehicle."""

    author = "virtual air-brake ECU"
    description = "Truck dual-circuit air brake, ABS modulators and longitudinal vehicle (FMI 2.0 CS)"
    ERROR = Fmi2Status.error

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        self.start_values()
        self.register_all(_TYPES, _ENUMS, None)  # None: continuous, pythonfmu's default

    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        """pythonfmu's model description, with the ModelStructure's InitialUnknowns FMI 2.0 asks for
        (every output is calculated at initialization, from the parameters)."""
        root = super().to_xml(model_options or {})
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs") if structure is not None else None
        if outputs is not None:
            initial = SubElement(structure, "InitialUnknowns")
            for unknown in outputs:
                SubElement(initial, "Unknown", attrib={"index": unknown.get("index")})
        return root

    def do_step(self, current_time: float, step_size: float) -> bool:
        reason = self.step(current_time, step_size)
        return True if reason is None else self._refuse(reason)

    def _refuse(self, reason: str) -> bool:
        """Log ``reason`` with status fmi2Error and refuse the step. pythonfmu 0.7 returns what do_step
        answers as fmi2OK (True) or fmi2Discard (False, and the slave wants to terminate); a Python
        exception would be fmi2Fatal, which leaves the instance unusable (docs/fmu.md)."""
        self.log(reason, Fmi2Status.error)
        return False
