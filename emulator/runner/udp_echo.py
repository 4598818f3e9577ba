"""On udp_multicast, the frames this process sent are told apart before they are unpacked.

python-can's udp_multicast delivers every frame to every socket on the group, the sender's own
included (it has no ``receive_own_messages``). Each frame received is a datagram that python-can
unpacks (msgpack, then a checked ``can.Message``): about 20 µs, spent on each of the ten frames a
lock-step ECU sends per frame and gets back, while its client's answer waits behind them
(docs/benchmarks.md, "Lock-step"). :class:`EchoSkippingReceiver` reads the bus's own socket
(``fileno()``) and drops a datagram that is, byte for byte, one this process sent
(``pack_message`` of it, python-can's own packing), unpacking only the others, as python-can does.
"""

from __future__ import annotations

import os
import select
import socket
from collections import deque

import can
from can.interfaces.udp_multicast import UdpMulticastBus
from can.interfaces.udp_multicast.utils import pack_message, unpack_message

#: The datagrams remembered as just sent (a frame's batch is ten; its echo comes within the frame).
MEMORY = 256
#: The largest datagram read (python-can's own limit for udp_multicast).
MAX_DATAGRAM = 4096
#: What :meth:`EchoSkippingReceiver.recv` returns for a datagram of this process's.
ECHO = object()


class EchoSkippingReceiver:
    """Receives from ``bus`` (a :class:`UdpMulticastBus`) as ``bus.recv`` does, but for its own frames."""

    def __init__(self, bus: UdpMulticastBus) -> None:
        self._sock = socket.socket(fileno=os.dup(bus.fileno()))
        self._order: deque[bytes] = deque()
        self._sent: dict[bytes, int] = {}

    @staticmethod
    def usable(bus: can.BusABC) -> bool:
        return isinstance(bus, UdpMulticastBus)

    def sent(self, msg: can.Message) -> None:
        """``msg`` went out (with its timestamp as sent): its datagram is remembered."""
        packed = pack_message(msg)
        self._order.append(packed)
        self._sent[packed] = self._sent.get(packed, 0) + 1
        if len(self._order) > MEMORY:
            old = self._order.popleft()
            left = self._sent[old] - 1
            if left:
                self._sent[old] = left
            else:
                del self._sent[old]

    def recv(self, timeout: float) -> can.Message | object | None:
        """The next frame (None: none within ``timeout`` [s]; :data:`ECHO`: one of ours)."""
        ready, _, _ = select.select([self._sock], [], [], timeout)
        if not ready:
            return None
        data = self._sock.recv(MAX_DATAGRAM)
        if data in self._sent:
            return ECHO
        try:
            return unpack_message(data, check=True)
        except Exception as exc:  # as python-can's own receive path names it
            raise can.CanOperationError("could not unpack received message") from exc

    def close(self) -> None:
        self._sock.close()
