"""J1939 29-bit identifiers: priority, parameter group number (PGN) and source address."""

from __future__ import annotations

SA_MASK = 0xFF
PDU1_LIMIT = 0xF0  # PDU format below this: PS is a destination address, not part of the PGN


def source_address(frame_id: int) -> int:
    return frame_id & SA_MASK


def pgn(frame_id: int) -> int:
    """The PGN of a 29-bit identifier (destination-specific PDU1 formats drop the PS byte)."""
    pf = (frame_id >> 16) & 0xFF
    dp = (frame_id >> 24) & 0x03
    ps = (frame_id >> 8) & 0xFF
    return (dp << 16) | (pf << 8) | (ps if pf >= PDU1_LIMIT else 0)


def with_source(frame_id: int, sa: int) -> int:
    """``frame_id`` sent from source address ``sa``."""
    if not 0 <= sa <= 0xFD:
        raise ValueError(f"source address {sa:#x} is outside 0x00-0xFD (0xFE, 0xFF are reserved)")
    return (frame_id & ~SA_MASK) | sa
