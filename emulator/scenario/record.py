"""What a scenario run leaves behind: per-frame rows (model, sensors) and every frame on the bus.

Row n is the frame boundary t_n = n * frame_s: the model state and the sensor
readings there, and the demand the ECU applied from t_n on. Bus signals are
decoded from the frames on demand and held from one frame to the next.

Rows and frames are numpy records in :class:`~emulator.output.spill.SpillTable`
tables, in fixed memory however long the run (a soak run's older rows are in
a temporary file); columns are computed from them vectorised, and the trace
CSV is built chunk by chunk (:meth:`Recording.model_chunks`).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import can
import numpy as np

from emulator.bus import dbc, indication, j1939, sensors
from emulator.bus.indication import Indication
from emulator.model.coefficients import KV, vehicle_slot
from emulator.model.observables import valve_displacements_rows
from emulator.model.states import N_STATES, PRESSURES, STROKES
from emulator.model.wheels import N_TRUTH, truth_rows
from emulator.output import csv_trace
from emulator.output.spill import SpillTable
from emulator.pipeline.tick import Ecu
from emulator.scenario import signals

SENSOR_ORDER = sensors.NAMES
#: The valve pistons' columns: the brake valve's two and the relay valve's.
PISTONS = ("y1_mm", "y2_mm", "yr_mm")
#: The ECU's view of the demand in the trace CSV: its state and each rejection count.
STATUS_COLUMNS = ("status.DemandState", *(f"status.{s}" for s in signals.BUS["EMULATOR_REJECTS"]))
#: The 10 ms messages' values in the trace CSV, as a receiver decodes them (no counters, CRCs).
TEN_MS_MESSAGES = ("CHAMBER_PRESSURES", "CIRCUIT_PRESSURES_1", "CIRCUIT_PRESSURES_2", "ROD_STROKES")
VEHICLE_MESSAGES = ("WHEEL_SPEEDS", "VEHICLE_MOTION", "EMULATOR_TRUTH")
BUS_COLUMNS = tuple(
    f"bus.{m}.{s}" for m in TEN_MS_MESSAGES for s in signals.BUS[m] if s not in ("Counter", "CRC")
)
#: ... and those of the vehicle's 10 ms messages, in a run with the vehicle.
VEHICLE_BUS_COLUMNS = tuple(
    f"bus.{m}.{s}" for m in VEHICLE_MESSAGES for s in signals.BUS[m] if s not in ("Counter", "CRC")
)


#: Rows of the trace CSV built at a time.
CSV_CHUNK_ROWS = 4096
#: Rows of a bus column decoded at a time (and frames scanned at a time: 22 B each).
COLUMN_CHUNK_ROWS = 65536
#: Rows of the row table read at a time for a column (0.7 kB each: the pages read are given back).
ROW_BLOCK_ROWS = 8192
#: Data bytes kept per frame in the frame table; a longer (CAN FD) frame keeps the rest aside.
FRAME_BYTES = 8
ROW_DTYPE = np.dtype(
    [
        ("y", "f8", (N_STATES,)),
        ("yh", "f8"),
        ("pistons", "f8", (3,)),
        ("truth", "f8", (N_TRUTH,)),
        ("sensors", "f8", (len(SENSOR_ORDER),)),
        ("pedal", "f8"),
        ("valves", "f8", (8,)),
        ("active", "f8"),
        ("steer", "f8"),
        ("accel", "f8"),
    ]
)
FRAME_DTYPE = np.dtype(
    [("t", "f8"), ("id", "u4"), ("extended", "u1"), ("dlc", "u1"), ("data", f"V{FRAME_BYTES}")]
)
#: Indications as small codes in a column's companion array (0: a value).
INDICATIONS = (None, *Indication)
#: A bus column over some rows: values (NaN: none) and indication codes.
Column = tuple[np.ndarray, np.ndarray]
#: Each bus column's last value and code, carried from one chunk of rows to the next.
Carry = dict[tuple[str, str], tuple[float, int]]


def frames_per_row(db, frame_s: float) -> int:
    """The frames a recording keeps per row, about: those the emulator sends per row at their DBC cycle
    times, and one received frame (the demand)."""
    per_s = sum(1e3 / m.cycle_time for m in db.messages if m.cycle_time and dbc.EMULATOR_NODE in m.senders)
    return math.ceil(per_s * frame_s + 1)


def bytes_per_row(db, frame_s: float) -> int:
    """What a recording takes per row on disk (rows and frames, spilled): one row and its frames."""
    return ROW_DTYPE.itemsize + frames_per_row(db, frame_s) * FRAME_DTYPE.itemsize


NO_TRUTH = np.zeros(N_TRUTH)
#: Each pressure state's column (<state>_kpa, gauge) and its state.
PRESSURE_COLUMNS = {f"{s.name}_kpa": int(s) for s in PRESSURES}
#: Where the coefficients hold the road-wheel steer angle.
STEER_SLOT = vehicle_slot(KV.STEER)
#: ... and the accelerator.
ACCEL_SLOT = vehicle_slot(KV.ACCEL)


def _pistons(y: np.ndarray, yh_m: float, c: np.ndarray) -> np.ndarray:
    """y1, y2, yr [m] at state ``y`` with the plunger at ``yh_m`` [m] (docs/model.md, Valves)."""
    return valve_displacements_rows(y[None, :], np.array([yh_m]), c)[0]


def _inputs(ecu: Ecu) -> tuple[int, ...]:
    return (*ecu.last.valves, *(0 if sp is None else 1 for sp in ecu.last.setpoints_kpa))


@dataclass(frozen=True)
class FaultWindow:
    id: str
    kind: str
    start_s: float
    end_s: float | None


@dataclass
class Recording:
    frame_s: float
    db: object
    faults: list[FaultWindow] = field(default_factory=list)
    p_atm: float = 0.0
    #: A run with the vehicle: its truth is recorded per row, and its columns are in the trace CSV.
    vehicle: bool = False
    #: The coefficients at the start (the wheels' radius, for their speeds in km/h).
    coefficients: np.ndarray | None = field(default=None, repr=False)
    _rows: SpillTable = field(default_factory=lambda: SpillTable(ROW_DTYPE), repr=False)
    _frames: SpillTable = field(default_factory=lambda: SpillTable(FRAME_DTYPE), repr=False)
    _long_data: dict[int, bytes] = field(default_factory=dict, repr=False)  # frame index: its data
    _last_t: float = field(default=-math.inf, repr=False)
    _columns: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    _indications: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    #: The vehicle's columns of the last block of rows read ((first row, rows), the columns).
    _vehicle_block: tuple[tuple[int, int], np.ndarray] = field(
        default=((-1, 0), np.zeros((0, 0))), repr=False
    )

    def row(self, ecu: Ecu) -> None:
        """Record the ECU's state at its current frame boundary."""
        r, shown = ecu.readings, ecu.indications
        sensed = [math.nan if n in shown else r[n] for n in SENSOR_ORDER]
        y = ecu.integrator.y.copy()
        c = ecu.integrator.coefficients  # as the faults leave them now (a road change: the friction)
        if self.coefficients is None:
            self.coefficients = c.copy()
        yh = ecu.last.plunger_m
        truth = truth_rows(y[None, :], c, c[STEER_SLOT : STEER_SLOT + 1])[0] if self.vehicle else NO_TRUTH
        steer = c[STEER_SLOT]
        row = (
            y,
            yh,
            _pistons(y, yh, c),
            truth,
            sensed,
            ecu.last_pedal_pct,
            _inputs(ecu),
            ecu.active_faults,
            steer,
            c[ACCEL_SLOT],
        )
        self._rows.append(row)

    def next_row(self, ecu: Ecu) -> None:
        """After a tick: the last row gets the demand applied from it on (and the valve pistons that
        demand sets), then the new row."""
        if len(self._rows):
            y, _, _, truth, sensed, _, _, active, steer_then, _ = self._rows.last
            yh = ecu.last.plunger_m
            c = ecu.integrator.coefficients
            pistons = _pistons(y, yh, c)  # as the frame's faults left them
            steer = c[STEER_SLOT]  # the steer angle the frame from this row ran with
            if self.vehicle and steer != steer_then:  # (the truth is the steer's: read again)
                truth = truth_rows(y[None, :], c, np.array([steer]))[0]
            accel = c[ACCEL_SLOT]
            row = (y, yh, pistons, truth, sensed, ecu.last_pedal_pct, _inputs(ecu), active, steer, accel)
            self._rows.replace_last(row)
        self.row(ecu)

    def clear_rows(self) -> None:
        """Forget every row and frame (a run whose clock has not started yet)."""
        self._rows.clear()
        self._frames.clear()
        self._long_data.clear()
        self._last_t = -math.inf
        self._vehicle_block = ((-1, 0), np.zeros((0, 0)))

    def frames(self, t_s: float, msgs: list[can.Message]) -> None:
        """Frames on the bus at ``t_s`` [s]; times never go back (the columns rely on the order)."""
        if not msgs:
            return
        if t_s < self._last_t:
            raise ValueError(f"frames at {t_s:g} s after frames at {self._last_t:g} s")
        self._last_t = t_s
        for m in msgs:
            data = bytes(m.data)
            if len(data) > FRAME_BYTES:
                self._long_data[len(self._frames)] = data
            self._frames.append((t_s, m.arbitration_id, m.is_extended_id, len(data), data[:FRAME_BYTES]))

    def close(self) -> None:
        """Give back the temporary files (the recording is not read after this)."""
        self._rows.close()
        self._frames.close()

    @property
    def bus(self) -> Iterator[tuple[float, can.Message]]:
        """Every frame on the bus as (simulated time [s], message), in order."""
        table = self._frames.array()
        for start in range(0, len(table), CSV_CHUNK_ROWS):
            chunk = table[start : start + CSV_CHUNK_ROWS]
            for k, (t, ident, ext, dlc, data) in enumerate(chunk.tolist()):
                payload = self._long_data.get(start + k, data[:dlc])
                msg = can.Message(timestamp=t, arbitration_id=ident, is_extended_id=bool(ext), data=payload)
                yield t, msg
            self._frames.release()

    @property
    def n_rows(self) -> int:
        return len(self._rows)

    @property
    def n_frames(self) -> int:
        return len(self._frames)

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.n_rows) * self.frame_s

    # The rows' fields whole, read-only (mapped from the temporary file in a long run): for tests and
    # short runs; the verdicts read :meth:`vehicle_blocks`, the other fields go through :meth:`column`.
    @property
    def states(self) -> np.ndarray:
        return self._rows.array()["y"]

    @property
    def pedal(self) -> np.ndarray:
        return self._rows.array()["pedal"]

    @property
    def valves(self) -> np.ndarray:
        return self._rows.array()["valves"]

    def vehicle_blocks(
        self,
        rows: slice | None = None,
        block_rows: int | None = None,
    ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """The rows (all, or ``rows``) a block at a time, as (t [s], states, pedal, the modulators' command
        bits and modes): what the vehicle's verdicts fold over, in memory that does not grow with the run."""
        r0, r1, _ = (rows or slice(0, self.n_rows)).indices(self.n_rows)
        block_rows = ROW_BLOCK_ROWS if block_rows is None else block_rows
        for b0 in range(r0, r1, block_rows):
            b1 = min(r1, b0 + block_rows)
            table = self._rows.array()[b0:b1]
            yield (
                np.arange(b0, b1) * self.frame_s,
                table["y"].copy(),
                table["pedal"].copy(),
                table["valves"].copy(),
            )
            self._rows.release()

    def column(self, name: str, *, cached: bool = True) -> np.ndarray:
        """The values of signal ``name`` (see :mod:`emulator.scenario.signals`) per row; ``cached``: kept
        for the next call (the verdicts' few signals; a figure's traces are computed and let go)."""
        if name in self._columns:
            return self._columns[name]
        values = self._compute(name, slice(0, self.n_rows))
        if cached:
            self._columns[name] = values
        return values

    def _compute(self, name: str, rows: slice) -> np.ndarray:
        if not name.startswith(("bus.", "status.")):  # a field of the rows, read a block at a time
            r0, r1, _ = rows.indices(self.n_rows)
            out = np.empty(max(0, r1 - r0))
            for b0 in range(r0, r1, ROW_BLOCK_ROWS):
                b1 = min(r1, b0 + ROW_BLOCK_ROWS)
                out[b0 - r0 : b1 - r0] = self._field(name, self._rows.array()[b0:b1], b0)
                self._rows.release()
            return out
        message, signal = signals.bus_of(name)
        values, _ = self._bus_column(message, signal)
        return values[rows]

    def _field(self, name: str, table: np.ndarray, first_row: int = 0) -> np.ndarray:
        """Signal ``name`` on the rows ``table`` of the recording (from row ``first_row`` on)."""
        if name in PISTONS:
            return table["pistons"][:, PISTONS.index(name)] * 1e3
        if name == "yh_mm":
            return table["yh"] * 1e3
        if name in PRESSURE_COLUMNS:
            i = PRESSURE_COLUMNS[name]
            return (table["y"][:, i] - self.p_atm) / 1e3
        if name.endswith("_mm") and not name.startswith(("bus.", "status.", "sensor.")):
            i = next(int(s) for s in STROKES if f"{s.name}_mm" == name)
            return table["y"][:, i] * 1e3
        if name == "pedal_pct":
            return table["pedal"]
        if name in csv_trace.VEHICLE_COLUMNS:
            if not self.vehicle:
                raise KeyError(f"{name}: a run without the vehicle has no such column")
            key = (first_row, len(table))
            if self._vehicle_block[0] != key:  # every vehicle column of a block, made once for all
                parts = csv_trace.vehicle_table(
                    table["y"],
                    table["truth"],
                    table["valves"][:, :4],
                    self.coefficients,
                    table["steer"],
                    table["accel"],
                )
                self._vehicle_block = (key, np.column_stack(parts))
            return self._vehicle_block[1][:, csv_trace.VEHICLE_COLUMNS.index(name)]
        if name == "active_faults":
            return table["active"]
        if name.startswith("sensor."):
            j = SENSOR_ORDER.index(name.removeprefix("sensor."))
            return table["sensors"][:, j]
        raise KeyError(name)

    def first_judged_row(self, name: str) -> int:
        """The first row a verdict judges signal ``name`` on: 0, but for a ``bus.``/``status.`` signal of a
        message the ECU starts sending later (the DBC's GenMsgStartDelayTime), the row of its first frame
        if that came by its start, else the start: a value not yet due is not missing."""
        if not name.startswith(("bus.", "status.")):
            return 0
        msg = self.db.get_message_by_name(signals.bus_of(name)[0])
        if dbc.EMULATOR_NODE not in msg.senders or not msg.cycle_time:
            return 0
        start_ms = dbc.schedule(self.db, msg, round(self.frame_s * 1e3)).start_ms
        start = round(start_ms / 1e3 / self.frame_s)
        seen = np.flatnonzero(~np.isnan(self.column(name)) | (self.indication_codes(name) != 0))
        return min(start, int(seen[0])) if seen.size else start

    def indication_codes(self, name: str) -> np.ndarray:
        """Per row, the code (an index of :data:`INDICATIONS`; 0: a value, or no frame yet) of the J1939
        indication a ``bus.``/``status.`` signal showed instead of a value; its :meth:`column` is NaN on
        those rows. A model or sensor signal shows none."""
        if not name.startswith(("bus.", "status.")):
            return np.zeros(self.n_rows, dtype=np.int8)
        message, signal = signals.bus_of(name)
        key = f"{message}.{signal}"
        if key not in self._indications:
            self._bus_column(message, signal)
        return self._indications[key]

    def _bus_column(self, message: str, signal: str) -> tuple[np.ndarray, np.ndarray]:
        """A bus signal per row, held from frame to frame (NaN before the first frame and where it showed an
        indication), and its indication codes per row (built chunk by chunk)."""
        carry: Carry = {}
        values, codes = np.full(self.n_rows, np.nan), np.zeros(self.n_rows, dtype=np.int8)
        for r0 in range(0, self.n_rows, COLUMN_CHUNK_ROWS):
            r1 = min(self.n_rows, r0 + COLUMN_CHUNK_ROWS)
            values[r0:r1], codes[r0:r1] = self._bus_chunk([(message, signal)], r0, r1, carry)[0]
            self._frames.release()
        self._indications[f"{message}.{signal}"] = codes
        return values, codes

    def _bus_chunk(self, wanted: list[tuple[str, str]], r0: int, r1: int, carry: Carry) -> list[Column]:
        """Rows r0..r1 of each (message, signal) in ``wanted``, each value held from the last frame at or
        before its row; ``carry`` holds each one's last value and code from the rows before r0, and is
        moved on to r1."""
        table = self._frames.array()
        t = table["t"]
        # the frames whose row round(t / frame_s) is in r0..r1 (frames are in time order)
        # bisect, not np.searchsorted: that copies a strided view whole, every page of the file with it
        lo = bisect.bisect_left(t, (r0 - 0.5) * self.frame_s)
        hi = bisect.bisect_left(t, (r1 - 0.5) * self.frame_s, lo)
        chunk = table[lo:hi]
        rows = np.rint(chunk["t"] / self.frame_s).astype(np.int64) - r0
        keys = j1939.pgn_key(chunk["id"])
        n = r1 - r0
        out = []
        for message, signal in wanted:
            msg = self.db.get_message_by_name(message)
            sig = msg.get_signal_by_name(signal)
            raw_of = dbc.Raw.of(sig)
            mine = (chunk["extended"] == 1) & (keys == j1939.pgn_key(msg.frame_id))
            mine &= (chunk["dlc"] == msg.length) & (rows >= 0) & (rows < n)
            raws = _raw_values(chunk["data"][mine], msg, sig)
            frame_codes = np.zeros(len(raws), dtype=np.int8)
            for raw in np.unique(raws[raws > raw_of.high]).tolist():  # the few raw values above the range
                shown = indication.of_raw(int(raw), sig.length, raw_of.high)
                frame_codes[raws == raw] = INDICATIONS.index(shown)
            frame_values = np.where(frame_codes == 0, raws * raw_of.scale + raw_of.offset, math.nan)
            latest = np.full(n, -1, dtype=np.int64)
            np.maximum.at(latest, rows[mine], np.arange(len(raws)))  # the last frame in each row
            latest = np.maximum.accumulate(latest)
            held = latest >= 0
            value0, code0 = carry.get((message, signal), (math.nan, 0))
            values, codes = np.full(n, value0), np.full(n, code0, dtype=np.int8)
            values[held], codes[held] = frame_values[latest[held]], frame_codes[latest[held]]
            if n:
                carry[(message, signal)] = (float(values[-1]), int(codes[-1]))
            out.append((values, codes))
        return out

    def frame_times(self, message: str) -> np.ndarray:
        """Times [s] of every frame of ``message`` on the bus."""
        key = j1939.pgn_key(self.db.get_message_by_name(message).frame_id)
        out = []
        for start in range(0, self.n_frames, COLUMN_CHUNK_ROWS):
            chunk = self._frames.array()[start : start + COLUMN_CHUNK_ROWS]
            mine = (chunk["extended"] == 1) & (j1939.pgn_key(chunk["id"]) == key)
            out.append(np.array(chunk["t"][mine]))
            self._frames.release()
        return np.concatenate(out) if out else np.zeros(0)

    def model_names(self) -> list[str]:
        """The columns of the trace CSV, grouped: time; the model as ``simulate`` writes it
        (pressures, strokes, valve pistons, the plunger and the pedal applied; with the vehicle its
        speed, distance, acceleration and per wheel speed, slip, friction, brake torque, command
        bits); the sensors; the faults active; the ECU's view of the demand (DemandState, the
        rejections by reason); and the values as sent on the bus (after the bus faults; empty
        until a message is first seen), the vehicle's 10 ms messages too in a run with it."""
        return [
            *csv_trace.columns(vehicle=self.vehicle, pedal=True),  # simulate's columns, in its order
            *(f"sensor.{n}" for n in SENSOR_ORDER),
            "active_faults",
            *STATUS_COLUMNS,
            *BUS_COLUMNS,
            *(VEHICLE_BUS_COLUMNS if self.vehicle else ()),
        ]

    def model_chunks(self, chunk_rows: int | None = None) -> Iterator[np.ndarray]:
        """The rows of the trace CSV (columns :meth:`model_names`), a block of ``chunk_rows`` (by default
        CSV_CHUNK_ROWS) at a time: the memory it takes does not grow with the run."""
        chunk_rows = CSV_CHUNK_ROWS if chunk_rows is None else chunk_rows
        names = self.model_names()
        model = names[1 : names.index("active_faults") + 1]
        bus = [signals.bus_of(n) for n in names[len(model) + 1 :]]
        carry: Carry = {}
        for r0 in range(0, self.n_rows, chunk_rows):
            r1 = min(self.n_rows, r0 + chunk_rows)
            rows = slice(r0, r1)
            cols = [np.arange(r0, r1) * self.frame_s, *(self._compute(n, rows) for n in model)]
            cols += [values for values, _ in self._bus_chunk(bus, r0, r1, carry)]
            self._frames.release()
            yield np.column_stack(cols)


def _raw_values(data: np.ndarray, msg, sig) -> np.ndarray:
    """The raw field of ``sig`` in each element of ``data`` (8-byte payloads of frames of ``msg``), as
    cantools decodes it without scaling: vectorised for a little-endian signal, frame by frame otherwise."""
    if not len(data):
        return np.zeros(0)
    if sig.byte_order == "little_endian":
        word = np.ascontiguousarray(data).view("<u8")
        out = ((word >> np.uint64(sig.start)) & np.uint64((1 << sig.length) - 1)).astype(np.int64)
        if sig.is_signed:
            out = np.where(out >= 1 << (sig.length - 1), out - (1 << sig.length), out)
        return out.astype(np.float64)
    decoded = (msg.decode(row.tobytes()[: msg.length], decode_choices=False, scaling=False) for row in data)
    return np.array([float(d[sig.name]) for d in decoded])
