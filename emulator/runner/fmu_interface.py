"""What the plant's FMUs have in common, whatever the FMI version: their variables, and the step.

The FMI 2.0 slave (:mod:`.fmu_slave`, pythonfmu) and the FMI 3.0 one (:mod:`.fmu3_slave`,
pythonfmu3) register these variables with their library's types and call :class:`PlantModel`
for the rest: the plant built at the end of initialization, a communication step of whole
frames, the outputs published (docs/fmu.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from emulator.bus import dbc
from emulator.model import parameters
from emulator.runner.plant import OUTPUTS, TRUTH, Plant, PlantInputError
from emulator.vehicle.parameters import DEFAULT_SURFACE, DEFAULT_VEHICLE, load_vehicle, road
from emulator.vehicle.setup import VehicleSetup

WHEELS = ("FL", "FR", "RL", "RR")
#: The FMU's own parameter set, if it was built with one (``emulator fmu --params``).
PARAMS_RESOURCE = "params.toml"
#: A communication step within this many frames of a whole number is that whole number.
STEP_SLACK_FRAMES = 1e-6
#: Units of the outputs, by the start of their name (in the variables' descriptions).
UNITS = {
    "Pressure": "kPa gauge",
    "Stroke": "mm",
    "WheelSpeed": "km/h",
    "LongitudinalAccel": "m/s^2",
    "VehicleSpeed": "km/h",
    "Distance": "m",
}


@dataclass(frozen=True)
class Variable:
    """One variable of the FMU: its name, type (real, integer, string), role and description."""

    name: str
    kind: str
    causality: str  # parameter, input, output
    description: str


def variables() -> list[Variable]:
    """Every variable, in the order the model description lists them."""
    out = [
        Variable("v0_kmh", "real", "parameter", "initial speed [km/h]"),
        Variable("vehicle", "string", "parameter", "bundled vehicle set or TOML file"),
        Variable("road", "string", "parameter", "surface under the wheels (left side)"),
        Variable("road_right", "string", "parameter", "surface under the right wheels (empty: as road)"),
        Variable("grade_pct", "real", "parameter", "grade, uphill positive [%]"),
        Variable("PedalPosition", "real", "input", "pedal [%]"),
    ]
    bits, setpoint = "command bits: 1 B backup, 2 I inlet, 4 E exhaust", "setpoint [kPa gauge]; below 0: none"
    for w in WHEELS:
        out.append(Variable(f"Valves{w}", "integer", "input", bits))
        out.append(Variable(f"Setpoint{w}", "real", "input", setpoint))
    stopped = TRUTH[-1]  # (an integer; the rest are reals with units)
    for name in (*OUTPUTS, *TRUTH[:-1]):
        unit = next(u for k, u in UNITS.items() if name.startswith(k))
        out.append(Variable(name, "real", "output", f"[{unit}]"))
    out.append(Variable(stopped, "integer", "output", "1: the vehicle is at rest"))
    return out


class PlantModel:
    """The plant behind an FMU's variables (a mixin of the slave classes: the values are attributes
    by the variables' names)."""

    #: The parameters' start values (``emulator fmu`` writes a subclass with the options it was given).
    DEFAULTS: ClassVar[dict[str, object]] = {
        "v0_kmh": 0.0,
        "vehicle": DEFAULT_VEHICLE,
        "road": DEFAULT_SURFACE,
        "road_right": "",
        "grade_pct": 0.0,
    }
    resources: str | None

    def start_values(self) -> None:
        """Every variable at its start value: the parameters' defaults, the inputs at rest."""
        for name, value in self.DEFAULTS.items():
            setattr(self, name, value)
        self.PedalPosition = 0.0
        for w in WHEELS:
            setattr(self, f"Valves{w}", 0)
            setattr(self, f"Setpoint{w}", -1.0)
        for v in variables():
            if v.causality == "output":
                setattr(self, v.name, 0 if v.kind == "integer" else 0.0)
        self._plant: Plant | None = None
        self._frame_s = dbc.frame_ms() / 1e3

    def register_all(self, types: dict[str, type], library: object, continuous: object) -> None:
        """Register :func:`variables` with the FMI library's variable ``types`` (by kind), causalities
        and variabilities (``library``: its Causality and Variability enums as ``causality`` and
        ``variability``); ``continuous``: its variability of a real input or output."""
        causality, variability = library.causality, library.variability
        for v in variables():
            if v.causality == "parameter":
                var = variability.fixed
            else:
                var = continuous if v.kind == "real" else variability.discrete
            role = {"causality": getattr(causality, v.causality), "variability": var}
            self.register_variable(types[v.kind](v.name, description=v.description, **role))

    #: The library's status of an error (the slaves set it).
    ERROR: ClassVar[object] = None

    def exit_initialization_mode(self) -> None:
        try:
            self.build_plant()
        except (ValueError, OSError, KeyError) as exc:
            self.log(f"the plant cannot be built: {exc}", self.ERROR)
            raise

    def build_plant(self) -> None:
        """The plant of the parameters' values (at the end of initialization); its outputs published."""
        own = None if self.resources is None else Path(self.resources) / PARAMS_RESOURCE
        setup = VehicleSetup(
            vehicle=load_vehicle(self.vehicle),
            road=road(self.road, self.road_right or None),
            grade_pct=float(self.grade_pct),
            v0_kmh=float(self.v0_kmh),
        )
        params = parameters.load(own if own is not None and own.exists() else None)
        self._plant = Plant(params, setup, self._frame_s)
        self.publish()

    def step(self, current_time: float, step_size: float) -> str | None:
        """One communication step of whole frames with the inputs held; the reason it is refused (the
        plant unchanged), or None."""
        frames = step_size / self._frame_s
        whole = round(frames)
        if whole < 1 or abs(frames - whole) > STEP_SLACK_FRAMES:
            return (
                f"communication step {step_size:g} s at t = {current_time:g} s: not a whole number of "
                f"{self._frame_s * 1e3:g} ms frames (the plant's frame, the DBC's cycle)"
            )
        if self._plant is None:
            return "a step before the initialization ended"
        bits = tuple(int(getattr(self, f"Valves{w}")) for w in WHEELS)
        setpoints = tuple(None if (sp := float(getattr(self, f"Setpoint{w}"))) < 0 else sp for w in WHEELS)
        try:
            self._plant.step(whole, float(self.PedalPosition), bits, setpoints)  # type: ignore[arg-type]
        except (PlantInputError, RuntimeError) as exc:  # (RuntimeError: the solver failed)
            return f"t = {current_time:g} s: {exc}"
        self.publish()
        return None

    def publish(self) -> None:
        for name, value in self._plant.outputs().items():
            setattr(self, name, int(value) if name == TRUTH[-1] else value)
