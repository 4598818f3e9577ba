"""``emulator demand``: BRAKE_DEMAND frames in cansend syntax, one per alive-counter value."""

from __future__ import annotations

import argparse

from emulator.bus import dbc, e2e
from emulator.bus.tester import TESTER_SOURCE_ADDRESS, DemandSender
from emulator.cli.commands import help_of
from emulator.cli.common_args import add_dbc, add_source_address


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demand",
        help=help_of("demand"),
        description="Prints the 16 BRAKE_DEMAND frames of a pedal position, counters 0 to 15 with "
        "their CRCs, as cansend arguments: play them in order every 10 ms, e.g. "
        "`while :; do for f in $(emulator demand --pedal 50); do cansend vcan0 $f; sleep 0.01; done; done`.",
    )
    p.add_argument("--pedal", type=float, required=True, metavar="PCT", help="pedal position [%%] 0-100")
    add_source_address(p, TESTER_SOURCE_ADDRESS, "the frames")
    add_dbc(p)
    p.set_defaults(func=_do_demand)


def _do_demand(args: argparse.Namespace) -> int:
    if not 0.0 <= args.pedal <= 100.0:
        raise ValueError(f"--pedal {args.pedal}: must be between 0 and 100 %")
    sender = DemandSender(dbc.load(args.dbc), source_address=args.source_address)
    for _ in range(e2e.COUNTER_MODULUS):
        m = sender.frame(args.pedal)
        print(f"{m.arbitration_id:08X}#{bytes(m.data).hex().upper()}")
    return 0
