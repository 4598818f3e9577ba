"""The 64-bit J1939 NAME (J1939-81 §4.1.1): who a node is, and its rank in address arbitration.

Bit fields, from the most significant: arbitrary address capable (1), industry
group (3), vehicle system instance (4), vehicle system (7), reserved (1),
function (8), function instance (5), ECU instance (3), manufacturer code
(11), identity number (21). Sent little-endian as the Address Claimed data.
A lower NAME wins a contended address.
"""

from __future__ import annotations

from dataclasses import dataclass

#: (field, width in bits), most significant first.
FIELDS: tuple[tuple[str, int], ...] = (
    ("arbitrary_address_capable", 1),
    ("industry_group", 3),
    ("vehicle_system_instance", 4),
    ("vehicle_system", 7),
    ("reserved", 1),
    ("function", 8),
    ("function_instance", 5),
    ("ecu_instance", 3),
    ("manufacturer_code", 11),
    ("identity_number", 21),
)
#: J1939 function 9 (industry group 0, global functions 0-127): brakes - system controller.
FUNCTION_BRAKES_SYSTEM_CONTROLLER = 9
INDUSTRY_GROUP_GLOBAL = 0
#: Vehicle system 0: non-specific (the emulator is not tied to a tractor or trailer).
VEHICLE_SYSTEM_NON_SPECIFIC = 0
#: The emulator's default identity number (21 bits): "1939" in hexadecimal digits.
DEFAULT_IDENTITY = 0x01939


@dataclass(frozen=True)
class Name:
    """A NAME by fields; :attr:`value` is the 64-bit number, :meth:`to_bytes` its wire form."""

    identity_number: int = DEFAULT_IDENTITY
    manufacturer_code: int = 0
    ecu_instance: int = 0
    function_instance: int = 0
    function: int = FUNCTION_BRAKES_SYSTEM_CONTROLLER
    reserved: int = 0
    vehicle_system: int = VEHICLE_SYSTEM_NON_SPECIFIC
    vehicle_system_instance: int = 0
    industry_group: int = INDUSTRY_GROUP_GLOBAL
    arbitrary_address_capable: bool = False

    def __post_init__(self) -> None:
        for field_name, bits in FIELDS:
            v = int(getattr(self, field_name))
            if not 0 <= v < 1 << bits:
                raise ValueError(f"J1939 NAME {field_name} {v}: must be 0 to {(1 << bits) - 1} ({bits} bits)")

    @property
    def value(self) -> int:
        v = 0
        for field_name, bits in FIELDS:
            v = (v << bits) | int(getattr(self, field_name))
        return v

    def to_bytes(self) -> bytes:
        return self.value.to_bytes(8, "little")

    @classmethod
    def from_bytes(cls, data: bytes) -> Name:
        v = int.from_bytes(bytes(data[:8]).ljust(8, b"\0"), "little")
        values = {}
        for field_name, bits in reversed(FIELDS):
            values[field_name] = v & ((1 << bits) - 1)
            v >>= bits
        values["arbitrary_address_capable"] = bool(values["arbitrary_address_capable"])
        return cls(**values)
