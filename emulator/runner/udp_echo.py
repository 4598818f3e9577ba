"""On udp_multicast, the lock-step loop's frames packed once, and told apart when they come back.

python-can's udp_multicast delivers every frame to every socket on the group, the sender's own
included (it has no ``receive_own_messages``). Each frame received is a datagram that python-can
unpacks (msgpack, then a checked ``can.Message``): about 20 µs, spent on each of the ten frames a
lock-step ECU sends per frame and gets back, while its client's answer waits behind them
(docs/benchmarks.md, session 19). :class:`UdpPath` packs each frame once with python-can's own
``pack_message``, sends that datagram with the bus's multicast socket, remembers it, and reads the
bus's socket (``fileno()``) itself, dropping a datagram that is, byte for byte, one it sent and
unpacking the others as python-can does. Where the bus has no such socket (another python-can
version), it sends with ``bus.send``.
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
#: What :meth:`UdpPath.recv` returns for a datagram of this process's.
ECHO = object()


class UdpPath:
    """Sends on ``bus`` (a :class:`UdpMulticastBus`) and receives from it as ``bus.send`` and
    ``bus.recv`` do, but its own frames come back as :data:`ECHO`."""

    def __init__(self, bus: UdpMulticastBus) -> None:
        self._bus = bus
        self._sock = socket.socket(fileno=os.dup(bus.fileno()))
        #: python-can's sender of packed datagrams (``bus.send`` packs, then calls it), if it has one.
        multicast = getattr(bus, "_multicast", None)
        self._send_packed = getattr(multicast, "send", None)
        self._order: deque[bytes] = deque()
        self._sent: dict[bytes, int] = {}

    @staticmethod
    def usable(bus: can.BusABC) -> bool:
        return isinstance(bus, UdpMulticastBus)

    def send(self, msg: can.Message) -> None:
        """Send ``msg`` (as ``bus.send`` would: the same datagram) and remember it."""
        packed = self.sent(msg)
        if self._send_packed is None or msg.is_fd:  # (bus.send refuses FD frames on a classic bus)
            self._bus.send(msg)
        else:
            self._send_packed(packed)

    def sent(self, msg: can.Message) -> bytes:
        """``msg`` went out (with its timestamp as sent): its datagram is remembered, and returned."""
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
        return packed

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
