"""What a sensor sends on the bus instead of a value: J1939's indications."""

from __future__ import annotations

from enum import Enum


class Indication(Enum):
    """What a sensor sends instead of a value."""

    NOT_AVAILABLE = "not available"  # J1939: all ones
    ERROR = "error"  # J1939: 0xFE in the top byte of the field
    OUT_OF_RANGE = "out of range"  # a raw value above the DBC maximum, below the error range


def raw_of(indication: Indication, bits: int, raw_high: int) -> int:
    """The raw field of ``bits`` bits for ``indication``: all ones (not available), 0xFE in the top byte
    (error), or the first raw value above the DBC maximum ``raw_high`` (out of range)."""
    ones = (1 << bits) - 1
    if indication is Indication.NOT_AVAILABLE:
        return ones
    error = (0xFE << (bits - 8)) if bits >= 8 else ones - 1
    if indication is Indication.ERROR:
        return error
    return min(raw_high + 1, error - 1)


def of_raw(raw: int, bits: int, raw_high: int) -> Indication | None:
    """What a raw field says instead of a value (the inverse of :func:`raw_of`); None: a value."""
    if raw <= raw_high:
        return None
    ones = (1 << bits) - 1
    if raw == ones:
        return Indication.NOT_AVAILABLE
    error = (0xFE << (bits - 8)) if bits >= 8 else ones - 1
    return Indication.ERROR if raw >= error else Indication.OUT_OF_RANGE
