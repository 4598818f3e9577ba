"""The other side of the bus: a demand sender and a frame decoder, built on cantools alone.

Used by the demo, the tests and the benchmarks to drive the emulator as an
EBS would: it encodes BRAKE_DEMAND with cantools (not with the emulator's own
packer), so tests cross-check the two.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import can
import cantools

from emulator.bus import dbc, e2e, j1939

TESTER_SOURCE_ADDRESS = 0x0B


@dataclass
class DemandSender:
    db: cantools.database.can.Database
    source_address: int = TESTER_SOURCE_ADDRESS
    counter: int = 0
    _msg: cantools.database.can.Message = field(init=False)

    def __post_init__(self) -> None:
        self._msg = dbc.message(self.db, "BRAKE_DEMAND")

    def frame(self, pedal_pct: float) -> can.Message:
        """The next BRAKE_DEMAND frame (counter +1 mod 16, CRC set)."""
        data = bytearray(self._msg.encode({"PedalPosition": pedal_pct, "Counter": self.counter, "CRC": 0}))
        self.counter = (self.counter + 1) % e2e.COUNTER_MODULUS
        return can.Message(arbitration_id=j1939.with_source(self._msg.frame_id, self.source_address),
                           is_extended_id=True, data=e2e.seal(data))  # fmt: skip


def decode(db: cantools.database.can.Database, msg: can.Message) -> tuple[str, dict] | None:
    """(message name, signals) of a frame of the DBC, matched by PGN (any source address)."""
    for m in db.messages:
        if j1939.pgn(m.frame_id) == j1939.pgn(msg.arbitration_id) and msg.is_extended_id:
            return m.name, m.decode(bytes(msg.data), decode_choices=False, scaling=True)
    return None
