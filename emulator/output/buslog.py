"""The bus log of a live run: python-can's writers by suffix, written whole or not at all.

``.log`` (candump ``-L``, also for a path with no suffix), ``.asc``, ``.blf``,
``.mf4`` (ASAM MDF4, needs asammdf: ``pip install 'air-brake-ecu[mf4]'``),
``.csv`` and ``.trc``. The frames go to a hidden temporary file beside the
target, which takes the target's name when the log is closed, so a reader
never finds a half-written log. Missing parent folders are created, as for
every output file of the emulator (:mod:`emulator.output.files`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import can
from can.util import channel2int

from emulator import __version__
from emulator.output import mf4
from emulator.output.files import atomic_write

#: Suffix -> python-can writer.
WRITERS: dict[str, type[can.Listener]] = {
    ".log": can.CanutilsLogWriter,
    ".asc": can.ASCWriter,
    ".blf": can.BLFWriter,
    ".mf4": can.MF4Writer,
    ".csv": can.CSVWriter,
    ".trc": can.TRCWriter,
}
DEFAULT_SUFFIX = ".log"


#: BLF keeps a channel number in 16 bits, counted from 1.
MAX_CHANNEL_NUMBER = 0xFFFE


def channel_number(channel: str) -> int | None:
    """The channel number python-can's numbered formats (ASC, BLF, ...) take from a channel's name
    (its trailing digits: vcan0 0, 239.74.163.2 2); None, their default channel, if it has none or
    one too large to keep."""
    n = channel2int(channel)
    return n if n is not None and 0 <= n < MAX_CHANNEL_NUMBER else None


class BusLogError(ValueError):
    """A log path that cannot be written; the message names the option and the path."""


class BusLog:
    """A listener that writes every frame it is called with; :meth:`close` puts the file in place."""

    def __init__(
        self, path: str | Path, *, channel: str, option: str = "--log", options: dict | None = None
    ) -> None:
        self.path = Path(path)
        #: The options that built the ECU, written beside the log when it closes (:func:`options_path`).
        self.options = options
        suffix = self.path.suffix.lower() or DEFAULT_SUFFIX
        writer = WRITERS.get(suffix)
        if writer is None:
            raise BusLogError(
                f"{option} {path}: unknown log format {suffix!r} "
                f"(expected {', '.join(WRITERS)}, or no suffix for candump)"
            )
        if writer is can.MF4Writer and not mf4.enable():
            raise BusLogError(f"{option} {path}: MF4 needs asammdf: pip install 'air-brake-ecu[mf4]'")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BusLogError(
                f"{option} {path}: cannot create the folder {self.path.parent}: {exc.strerror}"
            ) from None
        self._tmp = self.path.with_name(f".{self.path.name}.part{suffix}")
        kwargs = {"channel": channel} if writer is can.CanutilsLogWriter else {}
        # Every frame goes in on one channel: the bus sets a received frame's to its own (a name),
        # a sent frame has none, and the numbered formats would put the two on channels apart.
        self._channel = channel if writer is can.CanutilsLogWriter else channel_number(channel)
        try:
            self._writer = writer(self._tmp, **kwargs)
        except OSError as exc:
            raise BusLogError(f"{option} {path}: cannot write: {exc.strerror}") from None
        self.frames = 0

    def __call__(self, msg: can.Message) -> None:
        msg.channel = self._channel
        self._writer.on_message_received(msg)
        self.frames += 1

    def close(self) -> None:
        """Flush and close the writer, then give the file its name; the run's options beside it."""
        self._writer.stop()
        os.replace(self._tmp, self.path)
        if self.options is not None:
            with atomic_write(options_path(self.path)) as f:
                json.dump({"emulator": __version__, "options": self.options}, f, indent=1, default=str)
                f.write("\n")


def options_path(log: str | Path) -> Path:
    """Where the options of the run that wrote ``log`` are kept: ``<log>.options.json`` beside it, so
    that ``emulator replay`` builds the ECU as the run did without their being typed again."""
    log = Path(log)
    return log.with_name(log.name + ".options.json")


def read_options(log: str | Path) -> dict | None:
    """The options kept beside ``log`` (:func:`options_path`), or None if there are none."""
    path = options_path(log)
    if not path.exists():
        return None
    try:
        document = json.loads(path.read_text())
        return dict(document["options"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise BusLogError(f"{path}: not the options of a run ({exc})") from None
