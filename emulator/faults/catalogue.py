"""The fault catalogue: every kind, the seam it hooks, its parameters, and its code on the bus.

One table serves the scenario files (``kind: leak``), the EMULATOR_CONTROL
message (kind code, target index, value) and the documentation
(``emulator faults`` prints it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from emulator.bus import j1939, sensors
from emulator.faults import bus, pneumatic, sensor
from emulator.faults.params import REQUIRED, FaultError, Param


class Seam(StrEnum):
    """Where in the pipeline a fault acts (see :mod:`emulator.pipeline.tick`)."""

    DEMAND = "demand"  # frames received, before the demand is decoded
    PARAMETERS = "parameters"  # the model's coefficients
    SENSORS = "sensors"  # readings, before they are packed
    FRAMES = "frames"  # frames to send


SENSOR_NAMES = sensors.NAMES
ANY_MESSAGE = "all"
DEMAND_MESSAGE = "BRAKE_DEMAND"
#: The messages the ECU receives: bus faults on them act where they arrive (the demand seam).
INCOMING_MESSAGES = (DEMAND_MESSAGE, "VALVE_COMMANDS", "PRESSURE_DEMAND")


@dataclass(frozen=True)
class Kind:
    """A fault kind: ``params`` in order; ``target`` is the parameter EMULATOR_CONTROL's Target
    byte indexes (its choices), ``value`` the one its Value field carries (scaled by ``scale``)."""

    name: str
    seam: Seam
    doc: str
    params: tuple[Param, ...]
    make: Callable[..., Any]
    code: int
    target: str | None = None
    value: str | None = None
    scale: float = 1.0
    #: The message a bus kind always acts on (demand_loss: BRAKE_DEMAND).
    fixed_message: str | None = None

    def param(self, name: str) -> Param:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def build(self, given: dict[str, Any], resolve_message: Callable[[str], Any]) -> Any:
        """The fault object from checked parameters; unknown or missing names raise FaultError."""
        known = {p.name for p in self.params}
        unknown = sorted(set(given) - known)
        if unknown:
            raise FaultError(
                f"{unknown[0]}: not a parameter of {self.name} (it takes {', '.join(sorted(known))})"
            )
        values: dict[str, Any] = {}
        for p in self.params:
            if p.name in given:
                try:
                    values[p.name] = p.check(given[p.name])
                except FaultError as exc:
                    raise FaultError(f"{p.name}: {exc}") from None
            elif p.default is REQUIRED:
                raise FaultError(f"{p.name}: missing ({self.name} needs it: {p.expected()})")
            else:
                values[p.name] = p.default
        if self.seam is Seam.SENSORS:
            values.pop("sensor")  # which sensor is the fault set's business (Fault.params)
        if self.fixed_message is not None:
            values["target"] = resolve_message(self.fixed_message)
        elif "message" in values:
            values["target"] = resolve_message(values.pop("message"))
        return self.make(**values)


PRESSURE_STATES = pneumatic.PRESSURE_NAMES


def _messages(choices: tuple[str, ...]) -> Param:
    return Param("message", "choice", REQUIRED, choices=choices, doc="a message of the DBC")


WHEEL_SENSOR_NAMES = tuple(sensors.WHEEL_SENSORS)
SURFACE_NAMES = ("dry", "wet", "cobblestone-dry", "cobblestone-wet", "snow", "ice")


def _sensor_param() -> Param:
    return Param("sensor", "choice", REQUIRED, choices=SENSOR_NAMES, doc="a sensor of the sensor stage")


def kinds(messages: tuple[str, ...]) -> dict[str, Kind]:
    """The catalogue, for a DBC whose messages are ``messages`` (BRAKE_DEMAND and the emulator's)."""
    all_messages = (ANY_MESSAGE, *messages)
    diameter = Param("diameter_mm", "float", REQUIRED, low=0.01, high=30.0, unit="mm")
    out = [
        Kind(
            "leak",
            Seam.PARAMETERS,
            "an orifice from any pressure chamber to atmosphere",
            (Param("at", "choice", REQUIRED, choices=PRESSURE_STATES, doc="a pressure state"), diameter),
            pneumatic.Leak,
            1,
            target="at",
            value="diameter_mm",
            scale=0.01,
        ),
        Kind(
            "pipe_blockage",
            Seam.PARAMETERS,
            "a pipe's flow coefficient scaled",
            (
                Param("pipe", "choice", REQUIRED, choices=tuple(pneumatic.PIPE_PSI)),
                Param("factor", "float", REQUIRED, low=0.0, high=1.0),
            ),
            pneumatic.PipeBlockage,
            2,
            target="pipe",
            value="factor",
            scale=0.001,
        ),
        Kind(
            "circuit_rupture",
            Seam.PARAMETERS,
            "a pipe broken near its far end, venting to atmosphere",
            (
                Param("pipe", "choice", REQUIRED, choices=tuple(pneumatic.PIPE_PSI)),
                Param(
                    "diameter_mm",
                    "float",
                    12.0,
                    low=0.01,
                    high=30.0,
                    unit="mm",
                    doc="default: the paper's pipe bore",
                ),
            ),
            pneumatic.CircuitRupture,
            3,
            target="pipe",
            value="diameter_mm",
            scale=0.01,
        ),
        Kind(
            "reservoir_drained",
            Seam.PARAMETERS,
            "a reservoir emptied through its drain valve",
            (
                Param("reservoir", "choice", REQUIRED, choices=tuple(pneumatic.RESERVOIRS)),
                Param("diameter_mm", "float", 10.0, low=0.01, high=30.0, unit="mm"),
            ),
            pneumatic.ReservoirDrained,
            4,
            target="reservoir",
            value="diameter_mm",
            scale=0.01,
        ),
        Kind(
            "relay_stuck",
            Seam.PARAMETERS,
            "the relay valve's piston stuck closed or open",
            (Param("position", "choice", REQUIRED, choices=("closed", "open")),),
            pneumatic.RelayStuck,
            5,
            target="position",
        ),
        Kind(
            "valve_section_stuck",
            Seam.PARAMETERS,
            "a brake-valve section's piston stuck",
            (
                Param("section", "choice", REQUIRED, choices=(1, 2)),
                Param("position", "choice", "released", choices=("released", "lap", "applied")),
            ),
            pneumatic.ValveSectionStuck,
            6,
            target="section",
        ),
        Kind(
            "broken_spring",
            Seam.PARAMETERS,
            "a brake chamber's return spring broken",
            (Param("chamber", "choice", REQUIRED, choices=(1, 2, 3, 4)),),
            pneumatic.BrokenSpring,
            7,
            target="chamber",
        ),
        Kind(
            "solenoid_stuck",
            Seam.PARAMETERS,
            "a modulator's solenoid held open, closed or between",
            (
                Param("solenoid", "choice", REQUIRED, choices=pneumatic.SOLENOID_NAMES, doc="wheel-solenoid"),
                Param("opening", "float", REQUIRED, low=0.0, high=1.0, doc="1 open, 0 closed"),
            ),
            pneumatic.SolenoidStuck,
            8,
            target="solenoid",
            value="opening",
            scale=0.001,
        ),
        Kind(
            "road_change",
            Seam.PARAMETERS,
            "the road under both sides, or one (@left, @right), changes",
            (
                Param(
                    "road",
                    "choice",
                    REQUIRED,
                    choices=pneumatic.road_names(SURFACE_NAMES),
                    doc="a surface, or <surface>@left, <surface>@right",
                ),
            ),
            pneumatic.RoadChange,
            9,
            target="road",
        ),
        Kind(
            "compressor_failure",
            Seam.PARAMETERS,
            "the compressor delivers no air: the reservoirs are no longer refilled (engine running)",
            (),
            pneumatic.CompressorFailure,
            10,
        ),
        Kind(
            "governor_stuck",
            Seam.PARAMETERS,
            "the governor stuck delivering (past its cut-out) or idling (never delivers)",
            (
                Param(
                    "state",
                    "choice",
                    REQUIRED,
                    choices=tuple(pneumatic.GOVERNOR_STATES),
                    doc="delivering, idling",
                ),
            ),
            pneumatic.GovernorStuck,
            11,
            target="state",
        ),
        Kind(
            "engine_torque_loss",
            Seam.PARAMETERS,
            "the engine gives at most factor of its full-load torque (0: none)",
            (Param("factor", "float", REQUIRED, low=0.0, high=1.0, doc="1 healthy, 0 no torque"),),
            pneumatic.EngineTorqueLoss,
            12,
            value="factor",
            scale=0.001,
        ),
        Kind(
            "sensor_stuck",
            Seam.SENSORS,
            "reads a constant (the reading at its start, or value)",
            (
                _sensor_param(),
                Param("value", "float", None, low=-1e4, high=1e4, doc="the reading at the fault's start"),
            ),
            sensor.Stuck,
            20,
            target="sensor",
            value="value",
            scale=0.1,
        ),
        Kind(
            "sensor_offset",
            Seam.SENSORS,
            "adds a constant",
            (_sensor_param(), Param("offset", "float", REQUIRED, low=-1e4, high=1e4)),
            sensor.Offset,
            21,
            target="sensor",
            value="offset",
            scale=0.1,
        ),
        Kind(
            "sensor_gain",
            Seam.SENSORS,
            "multiplies by a factor",
            (_sensor_param(), Param("gain", "float", REQUIRED, low=-100.0, high=100.0)),
            sensor.Gain,
            22,
            target="sensor",
            value="gain",
            scale=0.001,
        ),
        Kind(
            "sensor_noise",
            Seam.SENSORS,
            "adds seeded Gaussian noise",
            (
                _sensor_param(),
                Param("sigma", "float", REQUIRED, low=0.0, high=1e3),
                Param("seed", "int", 0, low=0),
            ),
            sensor.Noise,
            23,
            target="sensor",
            value="sigma",
            scale=0.1,
        ),
        Kind(
            "sensor_drift",
            Seam.SENSORS,
            "adds rate x (time since the start)",
            (_sensor_param(), Param("rate", "float", REQUIRED, low=-1e4, high=1e4, unit="per s")),
            sensor.Drift,
            24,
            target="sensor",
            value="rate",
            scale=0.1,
        ),
        Kind(
            "sensor_dropout",
            Seam.SENSORS,
            "sends J1939 'not available'",
            (_sensor_param(),),
            sensor.Dropout,
            25,
            target="sensor",
        ),
        Kind(
            "sensor_out_of_range",
            Seam.SENSORS,
            "sends a raw value above the DBC range",
            (_sensor_param(),),
            sensor.OutOfRange,
            26,
            target="sensor",
        ),
        Kind(
            "sensor_error",
            Seam.SENSORS,
            "sends the J1939 'error' indicator",
            (_sensor_param(),),
            sensor.ErrorIndicator,
            27,
            target="sensor",
        ),
        Kind(
            "wheel_sensor_dropout",
            Seam.SENSORS,
            "a wheel-speed sensor loses its signal: reads 0 km/h",
            (Param("sensor", "choice", REQUIRED, choices=WHEEL_SENSOR_NAMES, doc="a wheel-speed sensor"),),
            sensor.Zero,
            28,
            target="sensor",
        ),
        Kind(
            "drop",
            Seam.FRAMES,
            "drops frames: all, every n-th, or at a seeded rate",
            (
                _messages(all_messages),
                Param("mode", "choice", "all", choices=("all", "every", "rate")),
                Param("n", "int", 2, low=1, high=1000),
                Param("rate", "float", 0.5, low=0.0, high=1.0),
                Param("seed", "int", 0, low=0),
            ),
            bus.Drop,
            40,
            target="message",
        ),
        Kind(
            "delay",
            Seam.FRAMES,
            "holds frames for a while",
            (
                _messages(all_messages),
                Param("delay_ms", "float", REQUIRED, low=0.0, high=60_000.0, unit="ms"),
            ),
            lambda target, delay_ms: bus.Delay(target, round(delay_ms / bus.FRAME_MS)),
            41,
            target="message",
            value="delay_ms",
        ),
        Kind(
            "duplicate",
            Seam.FRAMES,
            "sends each frame twice",
            (_messages(all_messages),),
            bus.Duplicate,
            42,
            target="message",
        ),
        Kind(
            "freeze_counter",
            Seam.FRAMES,
            "the alive counter stops (CRC still right)",
            (_messages(all_messages),),
            bus.FreezeCounter,
            43,
            target="message",
        ),
        Kind(
            "corrupt_crc",
            Seam.FRAMES,
            "the CRC byte is wrong",
            (_messages(all_messages),),
            bus.CorruptCrc,
            44,
            target="message",
        ),
        Kind(
            "silent",
            Seam.FRAMES,
            "stops sending (all: a silent ECU)",
            (Param("message", "choice", ANY_MESSAGE, choices=all_messages),),
            bus.Silent,
            45,
            target="message",
        ),
        Kind(
            "babble",
            Seam.FRAMES,
            "floods the bus with a high-priority identifier",
            (
                Param("message", "choice", ANY_MESSAGE, choices=all_messages),
                Param("frame_id", "int", 0, low=0, high=0x1FFFFFFF),
                Param("per_frame", "int", 10, low=1, high=400),
            ),
            bus.Babble,
            46,
            value="per_frame",
        ),
        Kind(
            "wrong_dlc",
            Seam.FRAMES,
            "frames of the wrong length",
            (_messages(all_messages), Param("dlc", "int", REQUIRED, low=0, high=8)),
            bus.WrongDlc,
            47,
            target="message",
            value="dlc",
        ),
        Kind(
            "demand_loss",
            Seam.DEMAND,
            "BRAKE_DEMAND frames lost before the ECU (the timeout policy acts)",
            (
                Param("mode", "choice", "all", choices=("all", "every", "rate")),
                Param("n", "int", 2, low=1, high=1000),
                Param("rate", "float", 1.0, low=0.0, high=1.0),
                Param("seed", "int", 0, low=0),
            ),
            bus.Drop,
            60,
            fixed_message=DEMAND_MESSAGE,
        ),
    ]
    return {k.name: k for k in out}


def seam_of(kind: Kind, given: dict[str, Any]) -> Seam:
    """Bus faults on the messages the ECU receives act where they arrive (the demand seam), the others
    where frames leave."""
    if kind.seam is Seam.FRAMES and given.get("message") in INCOMING_MESSAGES:
        return Seam.DEMAND
    return kind.seam


def describe(dtc_line: Callable[[str, tuple], str] | None = None) -> str:
    """The catalogue as text: kind, seam, what it does, its parameters (and ``dtc_line(kind)``)."""
    lines = []
    for k in CATALOGUE.values():
        lines.append(f"{k.name} [{k.seam}]: {k.doc}")
        for p in k.params:
            if p.default is REQUIRED:
                default = ""
            elif p.default is None:
                default = f", default: {p.doc}" if p.doc else ", optional"
            else:
                default = f", default {p.default}"
            lines.append(f"    {p.name}: {p.expected()}{default}")
        control = [f"Kind {k.code}"]
        if k.target is not None:
            control.append(f"Target = index of {k.target} (from 0)")
        if k.value is not None:
            control.append(f"Value = {k.value} / {k.scale:g}")
        lines.append("    EMULATOR_CONTROL: " + ", ".join(control))
        if dtc_line is not None:
            lines.append("    " + dtc_line(k.name, k.param(k.target).choices if k.target else ()))
    return "\n".join(lines)


#: Messages a bus fault can name, in the order EMULATOR_CONTROL's Target indexes them (after "all").
MESSAGES: tuple[str, ...] = (
    DEMAND_MESSAGE,
    "CHAMBER_PRESSURES",
    "CIRCUIT_PRESSURES_1",
    "CIRCUIT_PRESSURES_2",
    "ROD_STROKES",
    "EBC3",
    "B",
    "AIR1",
    "EMULATOR_STATUS",
    "EMULATOR_REJECTS",
    "EMULATOR_E2E",
    "VALVE_COMMANDS",
    "PRESSURE_DEMAND",
    "WHEEL_SPEEDS",
    "VEHICLE_MOTION",
    "EMULATOR_TRUTH",
    "EBC2",
    "CCVS1",
    "EMULATOR_REJECTS_VALVES",
    "EMULATOR_REJECTS_PRESSURE",
)
CATALOGUE: dict[str, Kind] = kinds(MESSAGES)
BY_CODE: dict[int, Kind] = {k.code: k for k in CATALOGUE.values()}


def message_target(db, name: str) -> bus.Target:
    """The frames a bus fault on ``name`` (a message of the DBC, or all) acts on."""
    if name == ANY_MESSAGE:
        return bus.Target(name, None)
    msg = db.get_message_by_name(name)
    key = j1939.pgn_key(msg.frame_id)
    names = {s.name: s for s in msg.signals}
    counter = names.get("Counter")
    if counter is None:
        return bus.Target(name, key)
    return bus.Target(name, key, counter.start, counter.length)
