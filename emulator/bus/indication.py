"""What a sensor sends on the bus instead of a value: J1939's indications."""

from __future__ import annotations

from enum import Enum


class Indication(Enum):
    """What a sensor sends instead of a value."""

    NOT_AVAILABLE = "not available"  # J1939: all ones
    ERROR = "error"  # J1939: 0xFE in the top byte of the field
    OUT_OF_RANGE = "out of range"  # a raw value above the DBC maximum, below the error range
