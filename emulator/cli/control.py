"""``emulator control``: the EMULATOR_CONTROL frame that injects or clears a fault, for cansend."""

from __future__ import annotations

import argparse

import yaml

from emulator.bus import dbc, e2e
from emulator.bus.tester import TESTER_SOURCE_ADDRESS
from emulator.cli.bus_args import whole_number
from emulator.cli.commands import help_of
from emulator.cli.common_args import add_source_address
from emulator.faults import control
from emulator.faults.catalogue import CATALOGUE
from emulator.faults.params import FaultError
from emulator.scenario.document import Loader


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "control",
        help=help_of("control"),
        description="Prints one cansend frame for a running `emulator run --allow-control`, e.g. "
        "`cansend vcan0 $(emulator control inject leak at=pk1 diameter_mm=2)`. See `emulator faults` "
        "for the kinds and their parameters.",
    )
    p.add_argument("action", choices=("inject", "clear", "clear-all", "restart"))
    p.add_argument("kind", nargs="?", help="fault kind (inject)")
    p.add_argument("params", nargs="*", metavar="NAME=VALUE", help="the kind's target and value parameters")
    p.add_argument("--slot", type=int, default=0, help="fault slot 0-15 (default 0)")
    p.add_argument(
        "--v0-kmh",
        type=float,
        default=0.0,
        metavar="V",
        help="restart: the vehicle's new speed [km/h] (default 0: standing)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=0.0,
        metavar="S",
        help="active for S seconds (default 0: until cleared)",
    )
    add_source_address(p, TESTER_SOURCE_ADDRESS, "the frame")
    counter = whole_number(0, e2e.COUNTER_MODULUS - 1, "an alive counter", "3")
    p.add_argument(
        "--counter",
        type=counter,
        default=0,
        metavar="N",
        help="alive counter 0-15 (default 0); the emulator refuses a frame that repeats "
        "the counter of the control frame before it: give each command the next",
    )
    p.set_defaults(func=_do_control)


def _do_control(args: argparse.Namespace) -> int:
    command = {
        "inject": control.INJECT,
        "clear": control.CLEAR,
        "clear-all": control.CLEAR_ALL,
        "restart": control.RESTART,
    }[args.action]
    kind = None
    params: dict = {}
    if command == control.INJECT:
        if args.kind is None:
            raise ValueError(
                "inject needs a fault kind: emulator control inject KIND NAME=VALUE ... "
                f"(one of {', '.join(CATALOGUE)})"
            )
        if args.kind not in CATALOGUE:
            raise ValueError(f"fault kind {args.kind!r}: expected one of {', '.join(CATALOGUE)}")
        kind = CATALOGUE[args.kind]
        for item in args.params:
            name, sep, value = item.partition("=")
            if not sep:
                raise ValueError(f"{item!r}: expected NAME=VALUE")
            params[name] = yaml.load(value, Loader=Loader)  # 2 -> int, 2.5 and 8e0 -> float, pk1 -> str
    elif args.kind or args.params:
        raise ValueError(f"{args.action} takes no fault kind or parameters (only --slot, or --v0-kmh)")
    if args.v0_kmh and command != control.RESTART:
        raise ValueError(f"--v0-kmh is for restart, not {args.action}")
    if command == control.RESTART and args.slot:
        raise ValueError("restart takes no --slot (it injects no fault)")
    try:
        msg = control.encode(
            dbc.load(),
            command,
            args.slot,
            kind,
            params,
            args.duration,
            args.source_address,
            args.counter,
            restart_kmh=args.v0_kmh,
        )
    except FaultError as exc:
        raise ValueError(str(exc)) from None
    print(f"{msg.arbitration_id:08X}#{bytes(msg.data).hex().upper()}")
    return 0
