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


#: Vector's interaction-layer attribute (CANoe, CANalyzer): the time from the start of sending to a
#: cyclic message's first frame [ms]. Offsets spread a node's messages over the frames, so that the
#: slower ones do not all go out in the same frame as the fast ones.
START_DELAY_ATTRIBUTE = "GenMsgStartDelayTime"


@dataclass(frozen=True)
class Schedule:
    """When a cyclic message goes out: every ``cycle_ms`` from ``start_ms`` on (t = 0: the first frame)."""

    cycle_ms: int
    start_ms: int = 0

    def due(self, t_ms: int) -> bool:
        return t_ms >= self.start_ms and (t_ms - self.start_ms) % self.cycle_ms == 0


def schedule(db: cantools.database.can.Database, msg: Message, frame_ms: int) -> Schedule:
    """``msg``'s cycle (GenMsgCycleTime) and start delay (:data:`START_DELAY_ATTRIBUTE`, 0 if the DBC
    does not define it), both multiples of the frame ``frame_ms``: a message can only go out in one."""
    cycle = int(msg.cycle_time or 0)
    where = f"{path_of(db)}: {msg.name}"
    if cycle <= 0:
        raise DbcError(f"{where}: no GenMsgCycleTime")
    attribute = msg.dbc.attributes.get(START_DELAY_ATTRIBUTE) if msg.dbc is not None else None
    definition = db.dbc.attribute_definitions.get(START_DELAY_ATTRIBUTE) if db.dbc is not None else None
    if attribute is not None:
        start = attribute.value
    elif definition is not None and definition.default_value is not None:
        start = definition.default_value
    else:
        start = 0
    for what, ms in (("GenMsgCycleTime", cycle), (START_DELAY_ATTRIBUTE, start)):
        if not isinstance(ms, int) or ms < 0 or ms % frame_ms:
            raise DbcError(f"{where}: {what} {ms!r}: expected a whole number of {frame_ms} ms frames")
    return Schedule(cycle, start)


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
