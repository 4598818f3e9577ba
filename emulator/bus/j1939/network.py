"""The emulator's J1939 node: address claim (J1939-81), requests and acknowledgements (J1939-21).

Clock-free like the rest of the pipeline: the node is told what arrived and
answers with frames; the real-time loop alone knows the wall clock and waits
:data:`CLAIM_WAIT_S` after the claim before the 10 ms loop starts.

- **Claim.** :meth:`Node.claim` gives the Address Claimed frame (PGN 60928, to
  global, our NAME as data). Nothing else may be sent before it.
- **Contention.** Another node's claim of our address: the lower NAME wins.
  Ours lower: we claim again. Theirs lower: we give the address up. Not
  arbitrary-address capable (the default): we send Cannot Claim (the claim
  from the null address 254) and go silent (:attr:`Node.state` is
  ``CANNOT_CLAIM``). Arbitrary-address capable: we claim the lowest address
  of :attr:`Node.dynamic_range` that no claim we have seen holds.
- **Requests** (PGN 59904) to us or to global are returned as :class:`Request`
  for the transmit stage to answer; a Request for Address Claimed is answered
  here. :func:`acknowledgement` builds the ACK/NACK (PGN 59392).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum, StrEnum

import can

from emulator.bus.j1939.ids import GLOBAL, NULL, destination_address, frame_id, pgn, source_address
from emulator.bus.j1939.name import Name

PGN_ADDRESS_CLAIMED = 60928  # 0xEE00
PGN_REQUEST = 59904  # 0xEA00
PGN_ACKNOWLEDGEMENT = 59392  # 0xE800
#: J1939-81: after its claim a node waits this long for a contending claim before it sends anything else.
CLAIM_WAIT_S = 0.250
#: J1939-81 priorities: Address Claimed and Request at 6; Acknowledgement at 6.
PRIORITY_NETWORK = 6
#: J1939 addresses 128-247 are the dynamic range, for arbitrary-address capable nodes to claim.
DYNAMIC_RANGE = range(128, 248)


class Control(IntEnum):
    """Acknowledgement control byte (J1939-21 §5.4.4)."""

    ACK = 0
    NACK = 1
    ACCESS_DENIED = 2
    CANNOT_RESPOND = 3


class State(StrEnum):
    CLAIMING = "claiming"  # claim sent, the wait not over
    NORMAL = "normal"  # the address is ours
    CANNOT_CLAIM = "cannot_claim"  # lost it and cannot take another: silent


@dataclass(frozen=True)
class Request:
    """A Request (PGN 59904) for ``pgn`` from ``requester``; ``to_us``: addressed to us (not global)."""

    pgn: int
    requester: int
    to_us: bool


def _frame(
    pgn_value: int, source: int, data: bytes, destination: int = GLOBAL, priority: int = PRIORITY_NETWORK
) -> can.Message:
    ident = frame_id(pgn_value, source, priority=priority, destination=destination)
    return can.Message(arbitration_id=ident, is_extended_id=True, data=data, is_rx=False)


def acknowledgement(control: Control, requested_pgn: int, requester: int, source: int) -> can.Message:
    """An Acknowledgement (PGN 59392) of ``requested_pgn``, sent to global with the requester in byte 4."""
    data = bytes([int(control), 0xFF, 0xFF, 0xFF, requester & 0xFF]) + requested_pgn.to_bytes(3, "little")
    return _frame(PGN_ACKNOWLEDGEMENT, source, data)


def request(requested_pgn: int, source: int, destination: int = GLOBAL) -> can.Message:
    """A Request (PGN 59904) for ``requested_pgn``: the 3-byte PGN, little-endian."""
    return _frame(PGN_REQUEST, source, requested_pgn.to_bytes(3, "little"), destination)


@dataclass
class Node:
    """Our node's address and its defence."""

    name: Name
    preferred: int
    dynamic_range: range = DYNAMIC_RANGE
    state: State = State.CLAIMING
    address: int | None = None
    #: Addresses other nodes have claimed, with their NAMEs (for picking a free one).
    others: dict[int, int] = field(default_factory=dict)
    #: What happened, for the ECU's log: one line per change of address.
    events: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not 0 <= self.preferred <= 0xFD:
            raise ValueError(f"J1939 source address {self.preferred:#x}: must be 0x00-0xFD")
        self.address = self.preferred

    @property
    def silent(self) -> bool:
        return self.state is State.CANNOT_CLAIM

    def claim(self) -> list[can.Message]:
        """The Address Claimed frame for our address (Cannot Claim once the address is lost)."""
        source = NULL if self.address is None else self.address
        return [_frame(PGN_ADDRESS_CLAIMED, source, self.name.to_bytes())]

    def settle(self) -> None:
        """The claim wait passed without a lower NAME: the address is ours."""
        if self.state is State.CLAIMING:
            self.state = State.NORMAL

    def handles(self, msg: can.Message) -> bool:
        if not msg.is_extended_id:
            return False
        p = pgn(msg.arbitration_id)
        return p in (PGN_ADDRESS_CLAIMED, PGN_REQUEST)

    def receive(self, msg: can.Message) -> tuple[list[can.Message], Request | None]:
        """Frames to send in answer to ``msg`` (a claim or a request), and a request for the transmit
        stage to answer (None if there is none, or it was answered here)."""
        ident = msg.arbitration_id
        sa = source_address(ident)
        if pgn(ident) == PGN_ADDRESS_CLAIMED:
            return self._contend(sa, bytes(msg.data)), None
        da = destination_address(ident)
        if self.silent or (da != GLOBAL and da != self.address) or len(msg.data) < 3:
            return [], None
        requested = int.from_bytes(bytes(msg.data[:3]), "little")
        if requested == PGN_ADDRESS_CLAIMED:
            return self.claim(), None
        if self.state is not State.NORMAL:
            return [], None
        return [], Request(requested, sa, da != GLOBAL)

    def _contend(self, sa: int, data: bytes) -> list[can.Message]:
        if len(data) != 8 or sa == NULL:
            return []  # a Cannot Claim frees nothing and takes nothing
        theirs = int.from_bytes(data, "little")
        self.others[sa] = theirs
        if self.address is None or sa != self.address or theirs == self.name.value:
            return []
        if self.name.value < theirs:
            return self.claim()  # we keep the address: say so again
        lost = self.address
        if not self.name.arbitrary_address_capable:
            self.address, self.state = None, State.CANNOT_CLAIM
            self.events.append(
                f"J1939: address {lost:#04x} lost to NAME {theirs:#018x} (ours "
                f"{self.name.value:#018x}); not arbitrary-address capable: Cannot Claim sent, "
                "transmission stopped"
            )
            return self.claim()
        free = [a for a in self.dynamic_range if a not in self.others and a != lost]
        if not free:
            self.address, self.state = None, State.CANNOT_CLAIM
            self.events.append(
                f"J1939: address {lost:#04x} lost and no free address in "
                f"{self.dynamic_range.start}-{self.dynamic_range.stop - 1}: Cannot Claim sent"
            )
            return self.claim()
        self.address, self.state = free[0], State.CLAIMING
        self.events.append(f"J1939: address {lost:#04x} lost to NAME {theirs:#018x}; claiming {free[0]:#04x}")
        return self.claim()
