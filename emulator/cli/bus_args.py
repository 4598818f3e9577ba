"""Bus options as python-can's own tools have them, with the emulator's default of socketcan/vcan0."""

from __future__ import annotations

import argparse
import errno
import gc
import logging
from collections.abc import Callable

import can
import can.cli
from can.interfaces.udp_multicast import UdpMulticastBus

DEFAULT_INTERFACE = "socketcan"
DEFAULT_CHANNEL = "vcan0"
UDP_GROUP = "239.74.163.2"
#: The channel a bus opens when none is given: ours for SocketCAN, python-can's own group for
#: udp_multicast (named, so that banners and logs say where the frames went).
DEFAULT_CHANNELS = {
    DEFAULT_INTERFACE: DEFAULT_CHANNEL,
    "udp_multicast": UdpMulticastBus.DEFAULT_GROUP_IPv6,
}


class BusError(RuntimeError):
    """The bus could not be opened; the message says how to get one."""


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """python-can's -i/--interface, -c/--channel, -b/--bitrate, --bus-kwargs ... (can.cli)."""
    can.cli.add_bus_arguments(
        parser, group_title="bus (as in python-can's tools; default socketcan on vcan0)"
    )


def resolve(ns: argparse.Namespace) -> None:
    """Fill interface/channel from python-can's config files and CAN_* variables, else the defaults
    (the same again on a namespace already resolved)."""
    given = {k: getattr(ns, k) for k in ("interface", "channel") if getattr(ns, k, None) is not None}
    try:
        config = can.util.load_config(config=given)
    except can.CanInterfaceNotImplementedError:
        config = {}
    ns.interface = config.get("interface") or given.get("interface") or DEFAULT_INTERFACE
    ns.channel = config.get("channel") or given.get("channel") or DEFAULT_CHANNELS.get(ns.interface)


class _HalfOpen(logging.Filter):
    """Drops python-can's "was not properly shut down" of a bus whose constructor failed."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "not properly shut down" not in record.getMessage()


def open_bus(ns: argparse.Namespace, **kwargs: object) -> can.BusABC:
    """The bus the options describe; a missing vcan0 gives one line saying what to do."""
    resolve(ns)
    # A bus whose constructor fails dies half-built, with its traceback; it never opened, so its
    # "not properly shut down" is noise beside the one line that says what went wrong.
    quiet = _HalfOpen()
    log = logging.getLogger("can.bus")
    log.addFilter(quiet)
    try:
        try:
            return can.cli.create_bus_from_namespace(ns, **kwargs)
        except (argparse.ArgumentError, OSError, can.CanError, ValueError, ImportError) as wrapped:
            error = BusError(_explain(ns, wrapped))
        gc.collect()
    finally:
        log.removeFilter(quiet)
    raise error


def _explain(ns: argparse.Namespace, wrapped: BaseException) -> str:
    exc = wrapped.__cause__ if isinstance(wrapped, argparse.ArgumentError) and wrapped.__cause__ else wrapped
    hint = ""
    if ns.interface == "socketcan":
        if getattr(exc, "errno", None) == errno.EAFNOSUPPORT:  # no AF_CAN: no vcan can be made either
            hint = (
                "; this kernel has no CAN support, so no vcan interface can be made here: use "
                f"--interface udp_multicast --channel {UDP_GROUP} (across processes) or "
                "--interface virtual"
            )
        else:
            hint = (
                f"; create {ns.channel} with `ip link add dev {ns.channel} type vcan; "
                f"ip link set up {ns.channel}`, or use --interface udp_multicast --channel {UDP_GROUP}"
            )
    return f"cannot open {ns.interface} bus {ns.channel}: {exc}{hint}"


def whole_number(low: int, high: int, what: str, example: str) -> Callable[[str], int]:
    """An argparse type: a whole number ``low``..``high`` in any base Python reads (0x80, 128)."""

    def parse(text: str) -> int:
        try:
            value = int(text, 0)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {what} (e.g. {example})") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{text}: {what} is {low}-{high} (0x{low:02X}-0x{high:02X})")
        return value

    return parse


#: argparse type of a J1939 source address (0xFE and 0xFF are the null and global addresses).
source_address = whole_number(0, 0xFD, "a J1939 source address", "0x80 or 128")


def log_channel(ns: argparse.Namespace) -> str:
    """The name a bus log gives the bus the options describe: its channel (vcan0 when none is given
    or configured, as :func:`open_bus` opens), or the interface's for a bus that has none (virtual)."""
    resolve(ns)
    return ns.interface if ns.channel is None else str(ns.channel)


def describe(ns: argparse.Namespace) -> str:
    """The bus the options describe, as the banners name it: interface and channel (the interface
    alone for a bus that has no channel)."""
    resolve(ns)
    return ns.interface if ns.channel is None else f"{ns.interface} {ns.channel}"
