"""What a scenario run leaves behind: per-frame rows (model, sensors) and every frame on the bus.

Row n is the frame boundary t_n = n * frame_s: the model state and the sensor
readings there, and the demand the ECU applied from t_n on. Bus signals are
decoded from the frames on demand and held from one frame to the next.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import can
import numpy as np

from emulator.bus import dbc, indication, j1939, sensors
from emulator.bus.indication import Indication
from emulator.model.states import PRESSURES, STROKES
from emulator.pipeline.tick import Ecu
from emulator.scenario import signals

SENSOR_ORDER = sensors.NAMES
#: The ECU's view of the demand in the trace CSV: its state and each rejection count.
STATUS_COLUMNS = ("status.DemandState", *(f"status.{s}" for s in signals.BUS["EMULATOR_REJECTS"]))
#: The 10 ms messages' values in the trace CSV, as a receiver decodes them (no counters, CRCs).
TEN_MS_MESSAGES = ("CHAMBER_PRESSURES", "CIRCUIT_PRESSURES_1", "CIRCUIT_PRESSURES_2", "ROD_STROKES")
BUS_COLUMNS = tuple(f"bus.{m}.{s}" for m in TEN_MS_MESSAGES
                    for s in signals.BUS[m] if s not in ("Counter", "CRC"))  # fmt: skip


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
    states: list[np.ndarray] = field(default_factory=list)
    sensors: list[list[float]] = field(default_factory=list)
    pedal: list[float] = field(default_factory=list)
    #: The modulators' inputs applied from each row on: command bits (fl, fr, rl, rr), then 1 for
    #: each wheel following a pressure setpoint.
    valves: list[tuple[int, ...]] = field(default_factory=list)
    active: list[int] = field(default_factory=list)
    bus: list[tuple[float, can.Message]] = field(default_factory=list)
    faults: list[FaultWindow] = field(default_factory=list)
    p_atm: float = 0.0
    _columns: dict[str, np.ndarray] = field(default_factory=dict, repr=False)
    _indications: dict[str, list] = field(default_factory=dict, repr=False)

    def row(self, ecu: Ecu) -> None:
        """Record the ECU's state at its current frame boundary."""
        self.states.append(ecu.integrator.y.copy())
        r, shown = ecu.readings, ecu.indications
        self.sensors.append([math.nan if n in shown else r[n] for n in SENSOR_ORDER])
        self.pedal.append(ecu.last_pedal_pct)
        self.valves.append(_inputs(ecu))
        self.active.append(ecu.active_faults)

    def next_row(self, ecu: Ecu) -> None:
        """After a tick: the last row gets the demand applied from it on, then the new row."""
        if self.pedal:
            self.pedal[-1] = ecu.last_pedal_pct
            self.valves[-1] = _inputs(ecu)
        self.row(ecu)

    def frames(self, t_s: float, msgs: list[can.Message]) -> None:
        for m in msgs:
            m.timestamp = t_s
            self.bus.append((t_s, m))

    @property
    def n_rows(self) -> int:
        return len(self.states)

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.n_rows) * self.frame_s

    def column(self, name: str) -> np.ndarray:
        """The values of signal ``name`` (see :mod:`emulator.scenario.signals`) per row."""
        if name not in self._columns:
            self._columns[name] = self._compute(name)
        return self._columns[name]

    def _compute(self, name: str) -> np.ndarray:
        if name.endswith("_kpa") and not name.startswith(("bus.", "status.", "sensor.")):
            i = next(int(s) for s in PRESSURES if f"{s.name}_kpa" == name)
            return (np.array([y[i] for y in self.states]) - self.p_atm) / 1e3
        if name.endswith("_mm") and not name.startswith(("bus.", "status.", "sensor.")):
            i = next(int(s) for s in STROKES if f"{s.name}_mm" == name)
            return np.array([y[i] for y in self.states]) * 1e3
        if name == "pedal_pct":
            return np.array(self.pedal)
        if name == "active_faults":
            return np.array(self.active, dtype=float)
        if name.startswith("sensor."):
            j = SENSOR_ORDER.index(name.removeprefix("sensor."))
            return np.array([row[j] for row in self.sensors])
        message, signal = signals.bus_of(name)
        return self._bus_column(message, signal)

    def indications(self, name: str) -> list[Indication | None]:
        """Per row, the J1939 indication a ``bus.``/``status.`` signal showed instead of a value (None: a
        value, or no frame yet); its :meth:`column` is NaN on those rows."""
        self.column(name)
        return self._indications.get(name, [None] * self.n_rows)

    def _bus_column(self, message: str, signal: str) -> np.ndarray:
        msg = self.db.get_message_by_name(message)
        sig = msg.get_signal_by_name(signal)
        raw_of = dbc.Raw.of(sig)
        key = j1939.pgn_key(msg.frame_id)
        out = np.full(self.n_rows, np.nan)
        shown: list[Indication | None] = [None] * self.n_rows
        seen = np.zeros(self.n_rows, dtype=bool)
        for t, m in self.bus:
            if m.is_extended_id and j1939.pgn_key(m.arbitration_id) == key and len(m.data) == msg.length:
                row = round(t / self.frame_s)
                if 0 <= row < self.n_rows:
                    raw = int(msg.decode(bytes(m.data), decode_choices=False, scaling=False)[signal])
                    seen[row] = True
                    shown[row] = indication.of_raw(raw, sig.length, raw_of.high)
                    out[row] = math.nan if shown[row] is not None else raw_of.decode(raw)
        # hold each value (or indication) until the next frame
        last, last_shown = np.nan, None
        for i in range(self.n_rows):
            if seen[i]:
                last, last_shown = out[i], shown[i]
            else:
                out[i], shown[i] = last, last_shown
        self._indications[f"bus.{message}.{signal}"] = shown
        self._indications[f"status.{signal}"] = shown
        return out

    def frame_times(self, message: str) -> np.ndarray:
        """Times [s] of every frame of ``message`` on the bus."""
        msg = self.db.get_message_by_name(message)
        key = j1939.pgn_key(msg.frame_id)
        return np.array(
            [t for t, m in self.bus if m.is_extended_id and j1939.pgn_key(m.arbitration_id) == key]
        )

    def model_table(self) -> tuple[list[str], np.ndarray]:
        """Columns and rows of the trace CSV, grouped: time; the model (pressures, strokes, the pedal
        applied); the sensors; the faults active; the ECU's view of the demand (DemandState, the
        rejections by reason); and the values as sent on the bus (after the bus faults; empty
        until a message is first seen)."""
        names = ["t_s", *(f"{s.name}_kpa" for s in PRESSURES), *(f"{s.name}_mm" for s in STROKES),
                 "pedal_pct", *(f"sensor.{n}" for n in SENSOR_ORDER), "active_faults",
                 *STATUS_COLUMNS, *BUS_COLUMNS]  # fmt: skip
        cols = [self.t, *(self.column(n) for n in names[1:])]
        return names, np.column_stack(cols)
