"""The ``emulator`` command: one subcommand per module (``emulator.cli.<name>``)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from emulator import __version__, compiled_model_cached
from emulator.cli import (
    abs_reference,
    campaign,
    control,
    demand,
    demo,
    early_stop,
    faults,
    replay,
    run,
    scenario,
    simulate,  # fmt: skip
)

SUBCOMMANDS = (simulate, run, replay, demo, demand, scenario, campaign, faults, control, abs_reference)
#: Commands that end cleanly on SIGTERM themselves (exit 0, summary, complete log).
STOPPABLE = ("run", "abs-reference")
#: The commands that integrate the model, and so compile it on their first run.
INTEGRATING = ("simulate", "run", "replay", "demo", "scenario", "campaign")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="emulator",
        description="Virtual air-brake ECU: a truck's dual-circuit air brake on CAN.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in SUBCOMMANDS:
        module.add_subparser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command not in STOPPABLE:
        early_stop.release()
    if args.command in INTEGRATING and not compiled_model_cached():
        print(f"compiling the model for this machine: a minute or two, the first run only (kept in "
              f"{os.environ['NUMBA_CACHE_DIR']})", file=sys.stderr, flush=True)  # fmt: skip
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader went away (e.g. `| head`): end quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, OSError, RuntimeError) as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
