"""``emulator replay``: a live run's log through the tick again; every frame it sent must come out alike.

So a live result can be told apart from the timing it ran with: what the EBS under test sent, and when
the loop took it, is in the log; the rest is the clock-free tick (:mod:`emulator.runner.log_replay`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import can

from emulator.bus.tester import message_of
from emulator.cli.run import add_common_ecu_arguments, add_control_arguments, ecu_from_namespace
from emulator.runner import log_replay

#: Log suffixes python-can reads with the frames' direction (sent or received).
READABLE = (".log", ".asc", ".blf")


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "replay",
        help="replay an `emulator run --log` through the tick and compare every frame it sent",
        description="Builds the ECU as `emulator run` did (give the run's ECU, vehicle and model options), "
        "runs each tick on the frames the live loop took in it, in the order taken, and compares every "
        "frame the run sent, byte for byte. Exit 0: all alike; 1: they differ (the first differences "
        "are printed). EMULATOR_STATUS's overrun count is taken from the log.",
    )
    p.add_argument("log", type=Path, help="the run's log: candump .log (or no suffix), .asc or .blf")
    p.add_argument(
        "--show", type=int, default=5, metavar="N", help="print the first N differences (default 5)"
    )
    add_control_arguments(p)
    add_common_ecu_arguments(p)
    p.set_defaults(func=_do_replay)


def _messages(path: Path) -> list[can.Message]:
    suffix = path.suffix.lower() or ".log"
    if suffix not in READABLE:
        raise ValueError(f"{path}: {suffix}: expected a log with each frame's direction "
                         f"({', '.join(READABLE)}, or no suffix for candump)")  # fmt: skip
    try:
        if suffix == ".log":
            return list(can.CanutilsLogReader(str(path)))
        return list(can.LogReader(str(path)))
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc.strerror}") from None
    except Exception as exc:  # the readers raise what their parsers do: name the file instead
        raise ValueError(f"{path}: cannot read as a {suffix} log: {exc}") from None


def _do_replay(args: argparse.Namespace) -> int:
    if args.show < 0:
        raise ValueError(f"--show {args.show}: must be 0 or more")
    messages = _messages(args.log)
    ecu = ecu_from_namespace(args)
    try:
        session = log_replay.split(messages, log_replay.batch_order(ecu))
    except ValueError as exc:
        raise ValueError(f"{args.log}: {exc}") from None
    mismatches = log_replay.replay(ecu, session)
    ticks = len(session.ticks)
    sent = len(session.first) + sum(len(t.sent) for t in session.ticks)
    if not mismatches:
        print(f"{args.log}: {ticks} ticks replayed, {sent} frames sent: every one as logged")
        return 0
    ticks_off = len({m.tick for m in mismatches})
    print(f"{args.log}: {ticks} ticks replayed, {sent} frames sent: {len(mismatches)} differ, in {ticks_off} "
          f"ticks (were the ECU's options those of the run?)")  # fmt: skip
    frame_s = ecu.frame_ms / 1e3
    for m in mismatches[: args.show]:
        message = message_of(ecu.status.db, m.arbitration_id, True)
        name = f"{m.arbitration_id:08X}" if message is None else f"{message.name} ({m.arbitration_id:08X})"
        print(f"  tick {m.tick}, sent at {m.tick * frame_s:.2f} s: {name} {m.difference()}")
    return 1
