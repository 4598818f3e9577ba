"""Bus options as python-can's own tools have them, with the emulator's default of socketcan/vcan0."""

from __future__ import annotations

import argparse
import errno

import can
import can.cli

DEFAULT_INTERFACE = "socketcan"
DEFAULT_CHANNEL = "vcan0"
UDP_GROUP = "239.74.163.2"


class BusError(RuntimeError):
    """The bus could not be opened; the message says how to get one."""


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """python-can's -i/--interface, -c/--channel, -b/--bitrate, --bus-kwargs ... (can.cli)."""
    can.cli.add_bus_arguments(
        parser, group_title="bus (as in python-can's tools; default socketcan on vcan0)"
    )


def _resolve(ns: argparse.Namespace) -> None:
    """Fill interface/channel from python-can's config files and CAN_* variables, else the defaults."""
    given = {k: getattr(ns, k) for k in ("interface", "channel") if getattr(ns, k, None) is not None}
    try:
        config = can.util.load_config(config=given)
    except can.CanInterfaceNotImplementedError:
        config = {}
    ns.interface = config.get("interface") or given.get("interface") or DEFAULT_INTERFACE
    ns.channel = (
        config.get("channel")
        or given.get("channel")
        or (DEFAULT_CHANNEL if ns.interface == DEFAULT_INTERFACE else None)
    )


def open_bus(ns: argparse.Namespace, **kwargs: object) -> can.BusABC:
    """The bus the options describe; a missing vcan0 gives one line saying what to do."""
    _resolve(ns)
    try:
        return can.cli.create_bus_from_namespace(ns, **kwargs)
    except (argparse.ArgumentError, OSError, can.CanError, ValueError, ImportError) as wrapped:
        exc = (
            wrapped.__cause__
            if isinstance(wrapped, argparse.ArgumentError) and wrapped.__cause__
            else wrapped
        )
        hint = ""
        if ns.interface == "socketcan":
            code = getattr(exc, "errno", None)
            if code == errno.EAFNOSUPPORT:
                hint = " (this kernel has no CAN support)"
            hint += (
                f"; create {ns.channel} with `ip link add dev {ns.channel} type vcan; "
                f"ip link set up {ns.channel}`, or use --interface udp_multicast --channel {UDP_GROUP}"
            )
        raise BusError(f"cannot open {ns.interface} bus {ns.channel}: {exc}{hint}") from None


def source_address(text: str) -> int:
    """argparse type of a J1939 source address, 0x00-0xFD, in any base Python reads (0x80, 128)."""
    try:
        value = int(text, 0)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an address (e.g. 0x80 or 128)") from None
    if not 0 <= value <= 0xFD:
        raise argparse.ArgumentTypeError(f"{text}: a J1939 source address is 0x00-0xFD")
    return value


def describe(ns: argparse.Namespace) -> str:
    return f"{ns.interface} {ns.channel}"
