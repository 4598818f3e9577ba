"""The options several subcommands share: the DBC, how long a run lasts, a source address.

Each is added by one function, so that its name, help and check are the same everywhere
(:mod:`emulator.cli.bus_args` does the same for the bus options).
"""

from __future__ import annotations

import argparse

from emulator.cli.bus_args import source_address
from emulator.inputs.duration import MAX_DURATION_S


def add_dbc(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--dbc PATH``: the DBC (default: the bundled one)."""
    p.add_argument("--dbc", metavar="PATH", help="the DBC (default: dbc/brake_emulator.dbc)")


def add_duration(p: argparse.ArgumentParser, *, required: bool = False, what: str | None = None) -> None:
    """``--duration S``, checked by :func:`emulator.inputs.duration.check_duration` when the run starts."""
    default = "simulated time [s]" if required else "run this long (default: until stopped)"
    p.add_argument(
        "--duration",
        type=float,
        required=required,
        metavar="S",
        help=f"{what or default}; at most {MAX_DURATION_S} s (a week)",
    )


def add_source_address(
    p: argparse.ArgumentParser | argparse._ArgumentGroup, default: int, whose: str
) -> None:
    """``--source-address SA``: the J1939 source address of ``whose`` frames."""
    p.add_argument(
        "--source-address",
        type=source_address,
        default=default,
        metavar="SA",
        help=f"J1939 source address of {whose} (default {default:#04x})",
    )
