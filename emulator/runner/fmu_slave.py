"""The plant as an FMI 2.0 co-simulation slave (pythonfmu): what ``emulator fmu`` packs.

Inputs (held over each communication step): ``PedalPosition`` [%], per wheel ``ValvesFL`` ...
(the command bits, 1 B, 2 I, 4 E) and ``SetpointFL`` ... [kPa gauge; below 0: none, the bits
rule]. Outputs: every sensor the DBC carries, by its signal's name (``PressureFL`` ...,
``WheelSpeedFL`` ..., ``LongitudinalAccel``), as read before the DBC's rounding, and the truth
(``VehicleSpeed``, ``Distance``, ``Stopped``). Parameters: ``v0_kmh``, ``vehicle``, ``road``,
``road_right`` (empty: as ``road``), ``grade_pct``; the model's parameter set is the FMU's own
(``resources/params.toml``) or the bundled one.

The communication step must be a whole number of the DBC's frames (10 ms): any other is refused,
its reason logged with status fmi2Error, as is an input the bus would refuse (pythonfmu returns
the refusal as fmi2Discard: :meth:`BrakePlantSlave._refuse`). The FMU runs where
Python and this package are installed (docs/fmu.md).
"""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status

from emulator.bus import dbc
from emulator.model import parameters
from emulator.runner.plant import OUTPUTS, Plant, PlantInputError
from emulator.vehicle.parameters import DEFAULT_SURFACE, DEFAULT_VEHICLE, load_vehicle, road
from emulator.vehicle.setup import VehicleSetup

WHEELS = ("FL", "FR", "RL", "RR")
#: The FMU's own parameter set, if it was built with one (``emulator fmu --params``).
PARAMS_RESOURCE = "params.toml"
#: A communication step within this many frames of a whole number is that whole number.
STEP_SLACK_FRAMES = 1e-6
#: Units of the outputs, by the start of their name (in the variables' descriptions).
UNITS = {"Pressure": "kPa gauge", "Stroke": "mm", "WheelSpeed": "km/h", "LongitudinalAccel": "m/s^2"}


class BrakePlantSlave(Fmi2Slave):
    """The virtual air-brake ECU's plant: the dual-circuit air brake, the modulators and the vehicle."""

    author = "virtual air-brake ECU"
    description = "Truck dual-circuit air brake, ABS modulators and longitudinal vehicle (FMI 2.0 CS)"
    #: The parameters' start values (``emulator fmu`` writes a subclass with the options it was given).
    DEFAULTS: ClassVar[dict[str, object]] = {
        "v0_kmh": 0.0,
        "vehicle": DEFAULT_VEHICLE,
        "road": DEFAULT_SURFACE,
        "road_right": "",
        "grade_pct": 0.0,
    }

    def __init__(self, **kwargs: object) -> None:
        super().__init__(**kwargs)
        for name, value in self.DEFAULTS.items():
            setattr(self, name, value)
        fixed = {"causality": Fmi2Causality.parameter, "variability": Fmi2Variability.fixed}
        self.register_variable(Real("v0_kmh", description="initial speed [km/h]", **fixed))
        self.register_variable(String("vehicle", description="bundled vehicle set or TOML file", **fixed))
        self.register_variable(String("road", description="surface under the wheels (left side)", **fixed))
        self.register_variable(String("road_right", description="surface under the right wheels", **fixed))
        self.register_variable(Real("grade_pct", description="grade, uphill positive [%]", **fixed))
        self.PedalPosition = 0.0
        self.register_variable(Real("PedalPosition", causality=Fmi2Causality.input, description="pedal [%]"))
        for w in WHEELS:
            setattr(self, f"Valves{w}", 0)
            setattr(self, f"Setpoint{w}", -1.0)
            self.register_variable(
                Integer(
                    f"Valves{w}",
                    causality=Fmi2Causality.input,
                    variability=Fmi2Variability.discrete,
                    description="modulator command bits: 1 B backup, 2 I inlet, 4 E exhaust",
                )
            )
            self.register_variable(
                Real(
                    f"Setpoint{w}",
                    causality=Fmi2Causality.input,
                    description="chamber pressure setpoint [kPa gauge]; below 0: none",
                )
            )
        for name in (*OUTPUTS, "VehicleSpeed", "Distance"):
            setattr(self, name, 0.0)
            unit = next((u for k, u in UNITS.items() if name.startswith(k)), None)
            unit = unit or {"VehicleSpeed": "km/h", "Distance": "m"}[name]
            self.register_variable(Real(name, causality=Fmi2Causality.output, description=f"[{unit}]"))
        self.Stopped = 0
        self.register_variable(
            Integer(
                "Stopped",
                causality=Fmi2Causality.output,
                variability=Fmi2Variability.discrete,
                description="1: the vehicle is at rest",
            )
        )
        self._plant: Plant | None = None
        self._frame_s = dbc.frame_ms() / 1e3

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

    def _params(self) -> parameters.ParameterSet:
        own = None if self.resources is None else Path(self.resources) / PARAMS_RESOURCE
        return parameters.load(own if own is not None and own.exists() else None)

    def exit_initialization_mode(self) -> None:
        try:
            setup = VehicleSetup(
                vehicle=load_vehicle(self.vehicle),
                road=road(self.road, self.road_right or None),
                grade_pct=float(self.grade_pct),
                v0_kmh=float(self.v0_kmh),
            )
            self._plant = Plant(self._params(), setup, self._frame_s)
        except (ValueError, OSError, KeyError) as exc:
            self.log(f"the plant cannot be built: {exc}", Fmi2Status.error)
            raise
        self._publish()

    def do_step(self, current_time: float, step_size: float) -> bool:
        frames = step_size / self._frame_s
        whole = round(frames)
        if whole < 1 or abs(frames - whole) > STEP_SLACK_FRAMES:
            return self._refuse(
                f"communication step {step_size:g} s at t = {current_time:g} s: not a whole number of "
                f"{self._frame_s * 1e3:g} ms frames (the plant's frame, the DBC's cycle)"
            )
        if self._plant is None:
            return self._refuse("do_step before the initialization ended")
        bits = tuple(int(getattr(self, f"Valves{w}")) for w in WHEELS)
        setpoints = tuple(None if (sp := float(getattr(self, f"Setpoint{w}"))) < 0 else sp for w in WHEELS)
        try:
            self._plant.step(whole, float(self.PedalPosition), bits, setpoints)  # type: ignore[arg-type]
        except (PlantInputError, RuntimeError) as exc:  # (RuntimeError: the solver failed)
            return self._refuse(f"t = {current_time:g} s: {exc}")
        self._publish()
        return True

    def _refuse(self, reason: str) -> bool:
        """Log ``reason`` with status fmi2Error and refuse the step. pythonfmu 0.7 returns what do_step
        answers as fmi2OK (True) or fmi2Discard (False, and the slave wants to terminate); a Python
        exception would be fmi2Fatal, which leaves the instance unusable (docs/fmu.md)."""
        self.log(reason, Fmi2Status.error)
        return False

    def _publish(self) -> None:
        for name, value in self._plant.outputs().items():
            setattr(self, name, int(value) if name == "Stopped" else value)
