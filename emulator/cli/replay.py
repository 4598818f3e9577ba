"""``emulator replay``: a live run's log through the tick again; every frame it sent must come out alike.

So a live result can be told apart from the timing it ran with: what the EBS under test sent, and when
the loop took it, is in the log; the rest is the clock-free tick (:mod:`emulator.runner.log_replay`).
"""

from __future__ import annotations

import argparse
from collections.abc import Iterator
from pathlib import Path

import can

from emulator.bus.tester import message_of
from emulator.cli.commands import help_of
from emulator.cli.run import (
    add_common_ecu_arguments,
    add_control_arguments,
    ecu_from_namespace,
    recorded_options,
)
from emulator.output import buslog, mf4, progress
from emulator.pipeline.tick import Ecu
from emulator.runner import log_replay

#: Log suffixes python-can reads with the frames' direction (sent or received): every one `emulator run
#: --log` writes but .csv, whose columns have no direction.
READABLE = (".log", ".asc", ".blf", ".mf4", ".trc")


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "replay",
        help=help_of("replay"),
        description="Builds the ECU as `emulator run` did (give the run's ECU, vehicle and model options), "
        "runs each tick on the frames the live loop took in it, in the order taken, and compares every "
        "frame the run sent, byte for byte. Exit 0: all alike; 1: they differ (the first differences "
        "are printed). EMULATOR_STATUS's overrun count is taken from the log. The run's ECU options are "
        "read from LOG.options.json, which `run --log` and `demo` write beside the log; an option given "
        "here wins.",
    )
    p.add_argument(
        "log", type=Path, help="the run's log: candump .log (or no suffix), .asc, .blf, .mf4 or .trc"
    )
    p.add_argument(
        "--show", type=int, default=5, metavar="N", help="print the first N differences (default 5)"
    )
    p.add_argument(
        "--ignore-recorded-options",
        action="store_true",
        help="build the ECU from this command line's options alone, not from LOG.options.json",
    )
    add_control_arguments(p)
    add_common_ecu_arguments(p)
    p.set_defaults(func=_do_replay)


class UnreadableLog(ValueError):
    """A log that cannot be read; the message names it (and where its parser stopped)."""


def _messages(path: Path) -> Iterator[can.Message]:
    """The log's frames as they are read; a log that cannot be read is named in one line."""
    suffix = path.suffix.lower() or ".log"
    if suffix not in READABLE:
        raise UnreadableLog(
            f"{path}: {suffix}: expected a log with each frame's direction "
            f"({', '.join(READABLE)}, or no suffix for candump)"
        )
    if suffix == ".mf4" and not mf4.enable():
        raise UnreadableLog(f"{path}: MF4 needs asammdf: pip install 'air-brake-ecu[mf4]'")
    try:
        reader = can.CanutilsLogReader(str(path)) if suffix == ".log" else can.LogReader(str(path))
    except OSError as exc:
        raise UnreadableLog(f"{path}: cannot read: {exc.strerror}") from None
    with reader:
        frames, n = iter(reader), 0
        while True:
            try:
                msg = next(frames)
            except StopIteration:
                return
            except Exception as exc:  # the readers raise what their parsers do: name the file and place
                raise UnreadableLog(
                    f"{path}: cannot read as a {suffix} log after its frame {n}: {exc}"
                ) from None
            n += 1
            yield msg


def _do_replay(args: argparse.Namespace) -> int:
    if args.show < 0:
        raise ValueError(f"--show {args.show}: must be 0 or more")
    messages = _messages(args.log)
    recorded = None if args.ignore_recorded_options else buslog.read_options(args.log)
    if recorded is not None:  # the run kept its options beside its log: no need to type them again
        taken = recorded_options(args, recorded)
        print(f"the run's options from {buslog.options_path(args.log)}: {' '.join(taken) or 'the defaults'}")
    ecu = ecu_from_namespace(args)
    messages = log_replay.without_clock(messages, ecu.status.db)  # (a lock-step run's SIM_STEP frames)
    ticks = log_replay.read_ticks(messages, log_replay.batch_order(ecu))
    try:
        with progress.bar(ticks, unit="tick", desc=args.log.name) as counted:
            found = log_replay.replay(ecu, counted, keep=args.show)
    except UnreadableLog:
        raise
    except ValueError as exc:  # (the log read, but it is not a run's)
        raise ValueError(f"{args.log}: {exc}") from None
    # ticks as `emulator run` counts them: the first frame's batch (tick 0) and every one after it
    head = f"{args.log}: {found.ticks + 1} ticks replayed, {found.frames} frames sent"
    if found.cut:
        first = _name(ecu, found.cut[0][0])
        head += (
            f" (the log ends part way through tick {found.ticks}: its last {len(found.cut)} frames, "
            f"from {first} on, are not in it)"
        )
    if not found.differ:
        print(f"{head}: every one as logged")
        return 0
    print(f"{head}: {found.differ} differ (were the ECU's options those of the run?)")
    frame_s = ecu.frame_ms / 1e3
    for m in found.mismatches:
        name = _name(ecu, m.arbitration_id)
        print(f"  tick {m.tick}, sent at {m.tick * frame_s:.2f} s: {name} {m.difference()}")
    return 1


def _name(ecu: Ecu, frame_id: int) -> str:
    """A frame's message name and identifier, or the identifier alone for one the DBC does not have."""
    message = message_of(ecu.status.db, frame_id, True)
    return f"{frame_id:08X}" if message is None else f"{message.name} ({frame_id:08X})"
