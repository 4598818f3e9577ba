"""J1939 29-bit identifiers (J1939-21): priority, parameter group number (PGN), addresses.

Identifier bits: priority 28-26, extended data page 25, data page 24, PDU
format (PF) 23-16, PDU specific (PS) 15-8, source address 7-0. With PF below
240 (PDU1) the PS byte is a destination address and not part of the PGN.
"""

from __future__ import annotations

SA_MASK = 0xFF
PDU1_LIMIT = 0xF0  # PDU format below this: PS is a destination address, not part of the PGN
GLOBAL = 0xFF  # the global destination address
NULL = 0xFE  # the null source address: a node that has no address (Cannot Claim)
PRIORITY_SHIFT = 26


def source_address(frame_id: int) -> int:
    return frame_id & SA_MASK


def priority(frame_id: int) -> int:
    return (frame_id >> PRIORITY_SHIFT) & 0x7


def pgn(frame_id: int) -> int:
    """The PGN of a 29-bit identifier (destination-specific PDU1 formats drop the PS byte)."""
    pf = (frame_id >> 16) & 0xFF
    dp = (frame_id >> 24) & 0x03
    ps = (frame_id >> 8) & 0xFF
    return (dp << 16) | (pf << 8) | (ps if pf >= PDU1_LIMIT else 0)


def pgn_key(frame_id: int) -> int:
    """Data page, PF and PS without priority and source address: equal for one message from any sender.

    The receivers' match: one shift and mask per frame. For a PDU1 message it keeps the
    destination too, so it matches the message as addressed in the DBC.
    """
    return (frame_id >> 8) & 0x3FFFF


def destination_address(frame_id: int) -> int:
    """The destination of a PDU1 frame; GLOBAL for PDU2 (broadcast) frames."""
    pf = (frame_id >> 16) & 0xFF
    return (frame_id >> 8) & 0xFF if pf < PDU1_LIMIT else GLOBAL


def frame_id(pgn_value: int, source: int, *, priority: int = 6, destination: int = GLOBAL) -> int:
    """The identifier of PGN ``pgn_value`` from ``source`` (to ``destination`` if it is PDU1)."""
    pf = (pgn_value >> 8) & 0xFF
    ident = (priority & 0x7) << PRIORITY_SHIFT | (pgn_value & 0x3FF00) << 8 | (source & SA_MASK)
    ident |= (destination & 0xFF) << 8 if pf < PDU1_LIMIT else (pgn_value & 0xFF) << 8
    return ident


def with_source(frame_id: int, sa: int) -> int:
    """``frame_id`` sent from source address ``sa``."""
    if not 0 <= sa <= 0xFD:
        raise ValueError(f"source address {sa:#x} is outside 0x00-0xFD (0xFE, 0xFF are reserved)")
    return (frame_id & ~SA_MASK) | sa
