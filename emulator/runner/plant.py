"""The plant alone, stepped a whole number of frames at a time: what the FMU wraps (``emulator fmu``).

No bus and no ECU around it: per frame, the pedal [%] as plunger travel, and per wheel the
modulator's command bits and pressure setpoint, held over the frame, exactly as the offline runner
holds them (:func:`emulator.runner.offline.stream`); out, every sensor the DBC carries, as read
before the DBC's rounding, and the model's truth.
"""

from __future__ import annotations

from dataclasses import dataclass

from emulator.bus import sensors
from emulator.bus.transmit import LAYOUT
from emulator.inputs.profile import PEDAL_FULL_PCT, plunger_m
from emulator.model.commands import refusal
from emulator.model.parameters import ParameterSet
from emulator.solver.integrator import INPUTS_AT, N_INPUTS, Integrator, make_integrator, write_inputs
from emulator.vehicle.setup import VehicleSetup

#: The messages whose signals are the plant's outputs (the sensors; EMULATOR_TRUTH is added).
SENSOR_MESSAGES = ("CHAMBER_PRESSURES", "CIRCUIT_PRESSURES_1", "CIRCUIT_PRESSURES_2", "ROD_STROKES")
SENSOR_MESSAGES += ("WHEEL_SPEEDS", "VEHICLE_MOTION")
#: Output name (the DBC's signal) -> sensor name, in the DBC's order.
OUTPUTS: dict[str, str] = {sig: src for m in SENSOR_MESSAGES for sig, src in LAYOUT[m].items()}
#: The truth's outputs (EMULATOR_TRUTH's signals).
TRUTH = ("VehicleSpeed", "Distance", "Stopped")
#: The highest pressure setpoint a wheel takes [kPa gauge] (PRESSURE_DEMAND's range).
MAX_SETPOINT_KPA = 1000.0


class PlantInputError(ValueError):
    """An input the plant refuses; the message names it and its value."""


def check_inputs(pedal_pct: float, bits: tuple[int, ...], setpoints_kpa: tuple[float | None, ...]) -> None:
    """Refuse, by name, what the bus refuses too: a pedal outside 0-100 %, inlet and exhaust
    energised together (6, 7), a setpoint above 1000 kPa."""
    if not 0.0 <= pedal_pct <= PEDAL_FULL_PCT:
        raise PlantInputError(f"PedalPosition {pedal_pct:g} %: expected 0 to {PEDAL_FULL_PCT:g} %")
    for wheel, b, sp in zip(("FL", "FR", "RL", "RR"), bits, setpoints_kpa, strict=True):
        why = refusal(b)
        if why is not None:
            raise PlantInputError(f"Valves{wheel} {b}: {why}")
        if sp is not None and not 0.0 <= sp <= MAX_SETPOINT_KPA:
            raise PlantInputError(f"Setpoint{wheel} {sp:g} kPa: expected 0 to {MAX_SETPOINT_KPA:g} (or none)")


@dataclass
class Plant:
    """The air brake and the vehicle of ``setup``, at rest but for its initial speed."""

    params: ParameterSet
    setup: VehicleSetup
    frame_s: float

    def __post_init__(self) -> None:
        self.integrator: Integrator = make_integrator(
            self.params,
            frame_s=self.frame_s,
            coeffs=self.setup.coefficients(self.params),
            v0_mps=self.setup.v0_mps,
        )
        self._yh_full = self.params.si("input.yh_full")
        c = self.integrator.coefficients
        self._held = c[INPUTS_AT : INPUTS_AT + N_INPUTS]  # a view: writing it sets the model's inputs

    def step(
        self,
        frames: int,
        pedal_pct: float,
        bits: tuple[int, int, int, int],
        setpoints_kpa: tuple[float | None, float | None, float | None, float | None],
    ) -> None:
        """``frames`` frames with these inputs held (checked first: :func:`check_inputs`)."""
        check_inputs(pedal_pct, bits, setpoints_kpa)
        write_inputs(self._held, bits, setpoints_kpa)
        yh = plunger_m(pedal_pct, self._yh_full)
        for _ in range(frames):
            self.integrator.advance(yh)

    def outputs(self) -> dict[str, float]:
        """Every output of :data:`OUTPUTS` and :data:`TRUTH` at the current state."""
        y, c = self.integrator.y, self.integrator.coefficients
        readings = sensors.read(y, c)
        out = {sig: float(readings[src]) for sig, src in OUTPUTS.items()}
        out.update(sensors.truth(y, c))
        return out
