"""The ``emulator`` command: one subcommand per module (``emulator.cli.<name>``)."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Iterable, Sequence

from emulator import __version__, kernel
from emulator.cli import early_stop
from emulator.cli.commands import COMMANDS, help_of
from emulator.output import mf4

mf4.defer()  # before any subcommand imports python-can (and, through it, asammdf)

#: Commands that end cleanly on SIGTERM themselves (exit 0, summary, complete log).
STOPPABLE = ("run", "abs-reference")
#: The commands that integrate the model, and so compile it on their first run.
INTEGRATING = ("simulate", "run", "replay", "demo", "scenario", "campaign")


def build_parser(commands: Iterable[str] | None = None) -> argparse.ArgumentParser:
    """The parser, with the subcommands ``commands`` (by default every one) whole: their modules
    imported, every option there. The others are there by name and line only, enough for
    ``emulator --help`` and for argparse to name them, so that a command imports only its own module."""
    parser = argparse.ArgumentParser(
        prog="emulator",
        description="Virtual air-brake ECU: a truck's dual-circuit air brake on CAN.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    whole = set(COMMANDS) if commands is None else set(commands)
    for name, (module, _) in COMMANDS.items():
        if name in whole:
            importlib.import_module(f"emulator.cli.{module}").add_subparser(sub)
        else:
            sub.add_parser(name, help=help_of(name), add_help=False)
    return parser


def command_in(argv: Sequence[str]) -> str | None:
    """The subcommand ``argv`` names (its first word that is not an option), if it names one."""
    for word in argv:
        if not word.startswith("-"):
            return word if word in COMMANDS else None
    return None


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = command_in(argv)
    debug = "--debug" in (argv[: argv.index(command)] if command else argv)  # an option before the command
    try:
        return _main(argv, command)
    except KeyboardInterrupt:  # Ctrl-C, at any moment of any command but those that end on it themselves
        print("emulator: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (e.g. `| head`): end quietly, as Unix tools do
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (ValueError, OSError, RuntimeError) as exc:
        if debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    finally:
        mf4.undefer()


def _main(argv: list[str], command: str | None) -> int:
    args = build_parser([] if command is None else [command]).parse_args(argv)
    if args.command not in STOPPABLE:
        early_stop.release()
    if args.command in INTEGRATING and not kernel.compiled_model_cached():
        print(
            f"compiling the model for this machine: a minute or two, the first run only (kept in "
            f"{kernel.cache_folder()})",
            file=sys.stderr,
            flush=True,
        )
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
