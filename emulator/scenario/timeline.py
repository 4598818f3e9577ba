"""The demand a scenario sends: a pedal timeline sampled per frame, or recorded frames replayed.

Breakpoints and CSV rows are linear between points and held after the last;
segments (hold, step, ramp, sine) run one after the other from 0 % at t = 0.
A candump ``.log`` is replayed frame for frame (counter, CRC and all): each
BRAKE_DEMAND frame reaches the ECU at the first tick at or after its time,
counted from the first demand frame of the file.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import can
import numpy as np

from emulator.bus import dbc, j1939
from emulator.inputs import profile
from emulator.scenario.document import ScenarioError

#: The DBC's frame [s] (the one place it is read: dbc.frame_ms).
FRAME_S = dbc.frame_ms() / 1e3


@dataclass(frozen=True)
class Replay:
    """Recorded demand frames: (time from the first one [s], frame)."""

    frames: tuple[tuple[float, can.Message], ...]

    def ticks(self, frame_s: float = FRAME_S) -> dict[int, list[can.Message]]:
        out: dict[int, list[can.Message]] = {}
        for t, m in self.frames:
            out.setdefault(math.ceil(t / frame_s - 1e-9), []).append(m)
        return out


def from_breakpoints(
    points: tuple[tuple[float, float], ...], n_rows: int, frame_s: float = FRAME_S
) -> np.ndarray:
    """Pedal [%] at t_n = n frame_s, n < n_rows: linear between the points, held outside them
    (the same sampling as ``emulator simulate --pedal``)."""
    return profile.from_points(points).per_frame(n_rows, frame_s)


def from_segments(segments, n_rows: int, frame_s: float = FRAME_S) -> np.ndarray:
    """Pedal [%] per frame of a sequence of hold / step / ramp / sine segments from 0 % at t = 0."""
    t = np.arange(n_rows) * frame_s
    out = np.zeros(n_rows)
    now, value = 0.0, 0.0
    eps = 1e-9
    for seg in segments:
        if seg.kind == "step":
            value = seg.to
            out[t >= now - eps] = value
            continue
        end = now + seg.duration_s
        span = (t >= now - eps) & (t < end - eps)
        if seg.kind == "hold":
            out[span] = value
        elif seg.kind == "ramp":
            out[span] = value + (seg.to - value) * (t[span] - now) / seg.duration_s
            value = seg.to
        else:  # sine
            out[span] = seg.mean + seg.amplitude * np.sin(2 * np.pi * (t[span] - now) / seg.period_s)
            value = seg.mean + seg.amplitude * math.sin(2 * math.pi * seg.duration_s / seg.period_s)
        out[t >= end - eps] = value
        now = end
    return np.clip(out, 0.0, 100.0)


def read_csv(path: Path) -> tuple[tuple[float, float], ...]:
    """(t [s], percent) rows of a CSV; a first row that is not numbers is a header."""
    points: list[tuple[float, float]] = []
    try:
        with path.open(newline="") as f:
            for line_no, row in enumerate(csv.reader(f), start=1):
                if not row or all(not c.strip() for c in row):
                    continue
                try:
                    if len(row) != 2:
                        raise ValueError
                    t, v = float(row[0]), float(row[1])
                except ValueError:
                    if line_no == 1 and not points:
                        continue  # header
                    raise ScenarioError(
                        f"{path}:{line_no}: {','.join(row)!r}: expected two numbers t,percent"
                    ) from None
                if not math.isfinite(t) or not math.isfinite(v) or t < 0 or not 0 <= v <= 100:
                    raise ScenarioError(f"{path}:{line_no}: {','.join(row)!r}: expected t >= 0 s and 0-100 %")
                if points and t < points[-1][0]:
                    raise ScenarioError(
                        f"{path}:{line_no}: time {t:g} s goes back (previous {points[-1][0]:g})"
                    )
                points.append((t, v))
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc}") from None
    if not points:
        raise ScenarioError(f"{path}: no rows t,percent")
    return tuple(points)


#: Demand logs by suffix: candump -L, Vector ASC, Vector BLF (what ``emulator run --log`` writes).
LOG_READERS = {".log": "candump", ".asc": "asc", ".blf": "blf"}


def read_log(path: Path, db) -> Replay:
    """The BRAKE_DEMAND frames of a bus log, by its suffix: ``.log`` (candump -L), ``.asc``, ``.blf``."""
    kind = LOG_READERS.get(path.suffix.lower())
    if kind is None:
        raise ScenarioError(
            f"{path}: {path.suffix or 'no suffix'}: expected a bus log ({', '.join(LOG_READERS)})"
        )
    if kind == "candump":
        return read_candump(path, db)
    reader = can.ASCReader if kind == "asc" else can.BLFReader
    try:
        messages = list(reader(str(path)))
    except Exception as exc:  # the readers raise what their parsers do: name the file instead
        raise ScenarioError(f"{path}: cannot read as a {kind.upper()} log: {exc}") from None
    return _demand_frames(path, messages, db)


def _demand_frames(path: Path, messages, db) -> Replay:
    key = j1939.pgn_key(dbc.message(db, "BRAKE_DEMAND").frame_id)
    frames = [
        (m.timestamp, m) for m in messages if m.is_extended_id and j1939.pgn_key(m.arbitration_id) == key
    ]
    if not frames:
        raise ScenarioError(f"{path}: no BRAKE_DEMAND frames (identifier 0x{key << 8:08X} with any source)")
    t0 = frames[0][0]
    return Replay(tuple((t - t0, m) for t, m in frames))


def read_candump(path: Path, db) -> Replay:
    """The BRAKE_DEMAND frames of a candump -L log (any source address), times from the first."""
    key = j1939.pgn_key(dbc.message(db, "BRAKE_DEMAND").frame_id)
    frames: list[tuple[float, can.Message]] = []
    try:
        with path.open() as f:
            for line_no, line in enumerate(f, start=1):
                if not line.strip():
                    continue
                parts = line.split()
                if len(parts) < 3 or not parts[0].startswith("(") or "#" not in parts[2]:
                    raise ScenarioError(
                        f"{path}:{line_no}: {line.strip()!r}: expected a candump -L line "
                        "'(timestamp) interface id#data'"
                    )
        for m in can.CanutilsLogReader(path):
            if m.is_extended_id and j1939.pgn_key(m.arbitration_id) == key:
                frames.append((m.timestamp, m))
    except ScenarioError:
        raise
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"{path}: cannot read as a candump log: {exc}") from None
    if not frames:
        raise ScenarioError(f"{path}: no BRAKE_DEMAND frames (identifier 0x{key << 8:08X} with any source)")
    t0 = frames[0][0]
    return Replay(tuple((t - t0, m) for t, m in frames))
