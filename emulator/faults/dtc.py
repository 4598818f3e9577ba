"""The DTC (J1939-73 SPN and FMI) that each active fault of the catalogue shows in DM1.

SPNs: the standard one where J1939 has the quantity (EBC3's brake application
pressures 1091-1094, the circuit air pressures 1087/1088, the supply pressure
46, the brake application pressure 116, VDC2's steering angle 1807, its turns
1812, the yaw rate 1808 and the accelerations 1809/1810, the J1939 network 639); elsewhere one
from the manufacturer-assigned range 520192-524287 (:data:`PROPRIETARY`).
FMIs from J1939-73's table, per kind (:data:`KINDS`).
"""

from __future__ import annotations

from emulator.bus import sensors
from emulator.bus.j1939.diagnostics import Dtc, Lamp
from emulator.bus.sensors import APPLICATION
from emulator.faults import pneumatic
from emulator.faults.injector import Fault

#: J1939-73: SPNs 520192-524287 are assigned by the manufacturer.
PROPRIETARY = 520192
#: Standard SPNs of the quantities the emulator's sensors and pressure states measure.
STANDARD_SPN: dict[str, int] = {
    "pk1": 1091,
    "pk2": 1092,
    "pk3": 1093,
    "pk4": 1094,  # brake application pressure, per wheel (EBC3)
    "pz1": 1087,
    "pz2": 1088,  # service brake circuit 1 / 2 air pressure (AIR1)
    "pz3": 46,  # pneumatic supply pressure (AIR1)
    APPLICATION: 116,  # brake application pressure (B)
    "wfl": 789,
    "wfr": 790,
    "wrl": 791,
    "wrr": 792,  # wheel sensor ABS axle 1 left ... axle 2 right
    sensors.STEERING: 1807,  # steering wheel angle (VDC2)
    sensors.STEERING_TURNS: 1812,  # steering wheel turn counter
    sensors.YAW_RATE: 1808,  # yaw rate
    sensors.LATERAL: 1809,  # lateral acceleration
    sensors.ACCELERATION: 1810,  # longitudinal acceleration
}
SPN_J1939_NETWORK_1 = 639
#: Proprietary SPN blocks, by what they name.
_SENSORS = sensors.NAMES
_BLOCK = {
    "sensor": 0,
    "pressure": 64,
    "pipe": 128,
    "relay": 192,
    "valve_section": 200,
    "spring": 210,
    "solenoid": 220,
}

# FMIs (J1939-73): 0 above normal (most severe), 1 below normal (most severe), 2 erratic or incorrect,
# 5 current below normal / open circuit, 7 mechanical system not responding, 9 abnormal update rate,
# 12 bad intelligent device, 13 out of calibration, 18 below normal (moderately severe),
# 19 received network data in error.
#: kind -> (which parameter names the place, FMI, lamp)
KINDS: dict[str, tuple[str, int, Lamp]] = {
    "leak": ("at", 18, Lamp.RED_STOP),
    "pipe_blockage": ("pipe", 7, Lamp.RED_STOP),
    "circuit_rupture": ("pipe", 1, Lamp.RED_STOP),
    "reservoir_drained": ("reservoir", 1, Lamp.RED_STOP),
    "relay_stuck": ("", 7, Lamp.RED_STOP),
    "valve_section_stuck": ("section", 7, Lamp.RED_STOP),
    "broken_spring": ("chamber", 7, Lamp.RED_STOP),
    "solenoid_stuck": ("solenoid", 7, Lamp.RED_STOP),
}
#: Kinds that are no fault of the truck (a change of the world), or a fault the EBS cannot know (of
#: the engine, of the air processing unit): active, but no DTC in the brake node's DM1.
NO_DTC = frozenset({"road_change", "compressor_failure", "governor_stuck", "engine_torque_loss"})
KINDS |= {
    "sensor_stuck": ("sensor", 2, Lamp.AMBER_WARNING),
    "sensor_offset": ("sensor", 13, Lamp.AMBER_WARNING),
    "sensor_gain": ("sensor", 13, Lamp.AMBER_WARNING),
    "sensor_noise": ("sensor", 2, Lamp.AMBER_WARNING),
    "sensor_drift": ("sensor", 13, Lamp.AMBER_WARNING),
    "sensor_dropout": ("sensor", 5, Lamp.AMBER_WARNING),
    "sensor_out_of_range": ("sensor", 0, Lamp.AMBER_WARNING),
    "sensor_error": ("sensor", 12, Lamp.AMBER_WARNING),
    "wheel_sensor_dropout": ("sensor", 5, Lamp.AMBER_WARNING),
    "drop": ("", 9, Lamp.AMBER_WARNING),
    "delay": ("", 9, Lamp.AMBER_WARNING),
    "duplicate": ("", 19, Lamp.AMBER_WARNING),
    "freeze_counter": ("", 19, Lamp.AMBER_WARNING),
    "corrupt_crc": ("", 19, Lamp.AMBER_WARNING),
    "silent": ("", 9, Lamp.AMBER_WARNING),
    "babble": ("", 19, Lamp.AMBER_WARNING),
    "wrong_dlc": ("", 19, Lamp.AMBER_WARNING),
    "demand_loss": ("", 9, Lamp.AMBER_WARNING),
}
_BUS_KINDS = frozenset(
    {
        "drop",
        "delay",
        "duplicate",
        "freeze_counter",
        "corrupt_crc",
        "silent",
        "babble",
        "wrong_dlc",
        "demand_loss",
    }
)


def spn(kind: str, place: object) -> int:
    """The SPN of fault ``kind`` at ``place`` (a sensor, pressure state, pipe, section or chamber)."""
    if kind in _BUS_KINDS:
        return SPN_J1939_NETWORK_1
    if kind == "reservoir_drained":
        place = pneumatic.RESERVOIRS[str(place)].name  # z1 -> its pressure state pz1
    if isinstance(place, str) and place in STANDARD_SPN:
        return STANDARD_SPN[place]
    if kind.startswith("sensor_") or kind == "wheel_sensor_dropout":
        return PROPRIETARY + _BLOCK["sensor"] + _SENSORS.index(place)
    if kind in ("leak", "reservoir_drained"):
        return PROPRIETARY + _BLOCK["pressure"] + pneumatic.PRESSURE_NAMES.index(place)
    if kind in ("pipe_blockage", "circuit_rupture"):
        return PROPRIETARY + _BLOCK["pipe"] + int(place)
    if kind == "relay_stuck":
        return PROPRIETARY + _BLOCK["relay"]
    if kind == "valve_section_stuck":
        return PROPRIETARY + _BLOCK["valve_section"] + int(place)
    if kind == "solenoid_stuck":
        return PROPRIETARY + _BLOCK["solenoid"] + pneumatic.SOLENOID_NAMES.index(str(place))
    return PROPRIETARY + _BLOCK["spring"] + int(place)


def of(fault: Fault) -> Dtc | None:
    """The DTC an active fault shows (None for a kind of :data:`NO_DTC`)."""
    if fault.kind in NO_DTC:
        return None
    param, fmi, lamp = KINDS[fault.kind]
    return Dtc(spn(fault.kind, fault.params.get(param) if param else None), fmi, lamp)


def describe(kind: str, choices: tuple = ()) -> str:
    """One line for ``emulator faults``: the DTC the kind shows in DM1, per choice of its place."""
    if kind in NO_DTC:
        return "DM1: no DTC (none the brake ECU can know: the world's, the engine's, the air supply's)"
    param, fmi, lamp = KINDS[kind]
    if param and choices:
        where = f"SPN by {param}: " + ", ".join(f"{c} {spn(kind, c)}" for c in choices)
    else:
        where = f"SPN {spn(kind, None)}"
    return f"DM1: FMI {fmi}, {lamp.name.lower().replace('_', ' ')} lamp, {where}"
