"""The DBC: the single source of truth for identifiers, layouts, scaling, ranges and cycle times."""

from __future__ import annotations

import functools
import weakref
from dataclasses import dataclass
from pathlib import Path

import cantools
from cantools.database.can import Message, Signal

from emulator.bus import j1939

#: The repository's DBC (the package is installed editable from the checkout).
DEFAULT_DBC = Path(__file__).resolve().parents[2] / "dbc" / "brake_emulator.dbc"


#: The emulator's node in the DBC (the EBS under test is EBS).
EMULATOR_NODE = "EMU"


class DbcError(ValueError):
    """A DBC that cannot serve the emulator."""


@functools.cache
def default() -> cantools.database.can.Database:
    """The repository's DBC, loaded once (read-only use: the catalogue, scenario validation)."""
    return load()


def load(path: str | Path | None = None) -> cantools.database.can.Database:
    """Load the DBC strictly (overlapping or overlong signals are refused)."""
    path = Path(path) if path is not None else DEFAULT_DBC
    try:
        db = cantools.database.load_file(str(path), strict=True)
    except (OSError, cantools.database.UnsupportedDatabaseFormatError, ValueError) as exc:
        raise DbcError(f"{path}: cannot load the DBC: {exc}") from None
    _PATHS[db] = path
    return db


#: Where each loaded database came from (cantools' Database has no field for it), for errors.
_PATHS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def path_of(db: cantools.database.can.Database) -> str:
    """The file ``db`` was loaded from, for messages ("the DBC" if it was not loaded here)."""
    return str(_PATHS.get(db, "the DBC"))


@dataclass(frozen=True)
class Raw:
    """How a physical value becomes a raw field of a signal: clamped to the DBC range, rounded."""

    scale: float
    offset: float
    low: int
    high: int

    @classmethod
    def of(cls, signal: Signal) -> Raw:
        scale, offset = float(signal.scale), float(signal.offset)
        lo = signal.minimum if signal.minimum is not None else offset
        hi = signal.maximum if signal.maximum is not None else offset + scale * (2**signal.length - 1)
        return cls(scale, offset, round((lo - offset) / scale), round((hi - offset) / scale))

    def encode(self, value: float) -> int:
        raw = round((value - self.offset) / self.scale)
        return min(max(raw, self.low), self.high)

    def decode(self, raw: int) -> float:
        return raw * self.scale + self.offset


def frame_ms(db: cantools.database.can.Database | None = None) -> int:
    """The pipeline's frame [ms]: the shortest cycle time of the messages the emulator sends.

    The one place the period comes from: the tick, the offline runners, the demand's timeout
    in frames, the testers' pacing.
    """
    db = db or default()
    cycles = [int(m.cycle_time) for m in db.messages if m.cycle_time and EMULATOR_NODE in m.senders]
    if not cycles:
        raise DbcError(f"the DBC gives no message of node {EMULATOR_NODE} a GenMsgCycleTime")
    return min(cycles)


def message(db: cantools.database.can.Database, name: str) -> Message:
    try:
        return db.get_message_by_name(name)
    except KeyError:
        raise DbcError(f"{path_of(db)}: the DBC has no message {name}") from None


def pgn_of(msg: Message) -> int:
    return j1939.pgn(msg.frame_id)
