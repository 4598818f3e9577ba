"""The J1939-21 transport protocol's broadcast form (BAM): a message of 9 to 1785 bytes to global.

A Broadcast Announce Message (TP.CM, PGN 60416, control byte 32: size,
packets, the PGN carried) is followed by the data packets (TP.DT, PGN
60160: a sequence number and 7 bytes, the last padded with 0xFF). J1939-21
spaces the packets 50 to 200 ms apart; a 10 ms pipeline sends one every
:data:`PACKET_SPACING_FRAMES` frames. One BAM at a time per sender.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import can

from emulator.bus.j1939.ids import GLOBAL, frame_id

PGN_TP_CM = 60416  # 0xEC00
PGN_TP_DT = 60160  # 0xEB00
BAM = 32
#: J1939-21: 50-200 ms between the packets of a BAM; 60 ms keeps clear of the 50 ms limit under jitter.
PACKET_SPACING_MS = 60
BYTES_PER_PACKET = 7
MAX_SIZE = 255 * BYTES_PER_PACKET
#: J1939-21: multi-packet messages go at priority 7.
PRIORITY = 7


def packets(data: bytes) -> list[bytes]:
    """The TP.DT payloads of ``data``: sequence number 1.. then 7 bytes, the last padded with 0xFF."""
    out = []
    for k in range(0, len(data), BYTES_PER_PACKET):
        chunk = data[k : k + BYTES_PER_PACKET].ljust(BYTES_PER_PACKET, b"\xff")
        out.append(bytes([k // BYTES_PER_PACKET + 1]) + chunk)
    return out


def announce(pgn_value: int, size: int, count: int) -> bytes:
    """The TP.CM BAM payload."""
    return bytes([BAM]) + size.to_bytes(2, "little") + bytes([count, 0xFF]) + pgn_value.to_bytes(3, "little")


@dataclass
class BamSender:
    """Sends one long message at a time as a BAM, a packet per due frame."""

    frame_ms: int
    _queue: list[can.Message] = field(default_factory=list)
    _next_frame: int = 0

    @property
    def busy(self) -> bool:
        return bool(self._queue)

    def start(self, pgn_value: int, data: bytes, source: int, frame: int) -> list[can.Message]:
        """Begin a BAM of ``data`` as PGN ``pgn_value``: the TP.CM now, the packets by :meth:`due`."""
        if not 8 < len(data) <= MAX_SIZE:
            raise ValueError(f"a BAM carries 9 to {MAX_SIZE} bytes, not {len(data)}")
        if self.busy:
            raise RuntimeError("a BAM is under way")
        body = packets(data)
        cm = frame_id(PGN_TP_CM, source, priority=PRIORITY, destination=GLOBAL)
        dt = frame_id(PGN_TP_DT, source, priority=PRIORITY, destination=GLOBAL)
        self._queue = [can.Message(arbitration_id=dt, is_extended_id=True, data=p, is_rx=False) for p in body]
        self._next_frame = frame + self._spacing()
        announcement = announce(pgn_value, len(data), len(body))
        return [can.Message(arbitration_id=cm, is_extended_id=True, data=announcement, is_rx=False)]

    def _spacing(self) -> int:
        return -(-PACKET_SPACING_MS // self.frame_ms)

    def due(self, frame: int) -> list[can.Message]:
        """The packet to send at ``frame``, if one is due."""
        if not self._queue or frame < self._next_frame:
            return []
        self._next_frame = frame + self._spacing()
        return [self._queue.pop(0)]

    def cancel(self) -> None:
        self._queue.clear()
