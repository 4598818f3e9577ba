"""``--clock``: the wall clock or lock-step, and the lock-step options (``run``, ``demo --abs``,
``scenario --live``; docs/bus.md, Lock-step)."""

from __future__ import annotations

import argparse

from emulator.cli.bus_args import source_address
from emulator.runner.lockstep import START_TIMEOUT_S, TIMEOUT_MS

#: Exit status when a lock-step client did not answer in time.
EXIT_LOCKSTEP_TIMEOUT = 4
#: The clocks of ``--clock``: the wall clock (real time), or the clients' answers (lock-step).
CLOCKS = ("wall", "lockstep")
#: The lock-step client by default: the EBS.
DEFAULT_LOCKSTEP_CLIENT = 0x0B


def lockstep_clients(text: str) -> tuple[int, ...]:
    """``--lockstep-clients SA[,SA...]``: source addresses, 0-253, each once."""
    out = tuple(source_address(part.strip()) for part in text.split(",") if part.strip())
    if not out:
        raise argparse.ArgumentTypeError(f"{text!r}: give one source address or more, e.g. 0x0B,0x2A")
    if len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"{text!r}: an address is named twice")
    return out


def add_clock_arguments(p: argparse.ArgumentParser) -> None:
    """``--clock`` and the lock-step options (``run``, ``demo --abs``, ``scenario --live``)."""
    g = p.add_argument_group(
        "clock",
        "wall: real time; lockstep: each frame once every client has answered (docs/bus.md, Lock-step)",
    )
    g.add_argument(
        "--clock",
        choices=CLOCKS,
        default="wall",
        help="wall (default): a frame every 10 ms of wall time; lockstep: simulated time moves on when "
        "every lock-step client has sent SIM_STEP_DONE, as fast as they answer",
    )
    g.add_argument(
        "--lockstep-clients",
        type=lockstep_clients,
        default=None,
        metavar="SA[,SA...]",
        help="with --clock lockstep: the clients that must answer each SIM_STEP, in this order in the "
        f"tick (default {DEFAULT_LOCKSTEP_CLIENT:#04x}, the EBS)",
    )
    g.add_argument(
        "--lockstep-timeout-ms",
        type=int,
        default=TIMEOUT_MS,
        metavar="MS",
        help=f"with --clock lockstep: a client silent this long (wall) after a SIM_STEP ends the run, "
        f"exit {EXIT_LOCKSTEP_TIMEOUT} (default {TIMEOUT_MS})",
    )
    g.add_argument(
        "--lockstep-start-timeout-s",
        type=float,
        default=START_TIMEOUT_S,
        metavar="S",
        help=f"with --clock lockstep: how long the clients have to say READY (default {START_TIMEOUT_S:g})",
    )


def check_clock(args: argparse.Namespace) -> None:
    """The lock-step options only with ``--clock lockstep``."""
    if args.clock != "lockstep":
        given = [
            opt
            for opt, dest, default in (
                ("--lockstep-clients", "lockstep_clients", None),
                ("--lockstep-timeout-ms", "lockstep_timeout_ms", TIMEOUT_MS),
                ("--lockstep-start-timeout-s", "lockstep_start_timeout_s", START_TIMEOUT_S),
            )
            if getattr(args, dest) != default
        ]
        if given:
            raise ValueError(f"{', '.join(given)}: only with --clock lockstep")
    if not 1 <= args.lockstep_timeout_ms <= 3_600_000:
        raise ValueError(f"--lockstep-timeout-ms {args.lockstep_timeout_ms}: expected 1 to 3600000")
    if not 0 < args.lockstep_start_timeout_s <= 86_400:
        raise ValueError(f"--lockstep-start-timeout-s {args.lockstep_start_timeout_s:g}: expected (0, 86400]")
