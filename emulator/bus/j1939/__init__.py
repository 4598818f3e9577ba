"""SAE J1939 for the emulator's node: identifiers (J1939-21), NAME and address claim (J1939-81),
requests and acknowledgements, the transport protocol's BAM, and diagnostics (J1939-73)."""

from emulator.bus.j1939.ids import (
    GLOBAL,
    NULL,
    PDU1_LIMIT,
    SA_MASK,
    destination_address,
    frame_id,
    pgn,
    pgn_key,
    priority,
    source_address,
    with_source,
)

__all__ = [
    "GLOBAL",
    "NULL",
    "PDU1_LIMIT",
    "SA_MASK",
    "destination_address",
    "frame_id",
    "pgn",
    "pgn_key",
    "priority",
    "source_address",
    "with_source",
]
