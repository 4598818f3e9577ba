"""``emulator faults``: the fault catalogue, for scenario files and EMULATOR_CONTROL."""

from __future__ import annotations

import argparse

from emulator.cli.commands import help_of
from emulator.faults import dtc
from emulator.faults.catalogue import describe


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "faults",
        help=help_of("faults"),
        description="Every fault kind: the seam it acts at, its parameters (scenario files), and its "
        "code for EMULATOR_CONTROL (Kind byte; Target indexes the first choice parameter; Value "
        "carries the value parameter in units of its scale), and the DTC it shows in DM1.",
    )
    p.set_defaults(func=lambda _args: print(describe(dtc.describe)) or 0)
