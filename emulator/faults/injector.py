"""The faults of one run, each hooked at its seam for the time it is active.

:class:`FaultSet` is what the wrappers of :mod:`emulator.pipeline.seams`
consult: frames received (demand seam), the coefficients (parameters seam),
the sensor readings (sensors seam) and the frames to send (frames seam). A
fault is active for start_s <= t < end_s in simulated time (end None: until
cleared). With no active fault, every hook returns its input untouched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from emulator.bus.indication import Indication
from emulator.bus.sensors import APPLICATION, Readings
from emulator.faults.catalogue import Seam

CHAMBER_SENSORS = ("pk1", "pk2", "pk3", "pk4")


@dataclass
class Fault:
    """One fault of a run: what it is (``kind``, ``params``), where, and when."""

    id: str
    kind: str
    seam: Seam
    obj: Any
    start_s: float
    end_s: float | None = None
    params: dict[str, Any] = field(default_factory=dict)

    def active(self, t_s: float) -> bool:
        # A tolerance of a microsecond: times are frame_index * frame_s, windows are given in decimals.
        return t_s >= self.start_s - 1e-9 and (self.end_s is None or t_s < self.end_s - 1e-9)


@dataclass
class FaultSet:
    """Faults by id; the healthy coefficients they start from."""

    base_coefficients: np.ndarray
    faults: dict[str, Fault] = field(default_factory=dict)
    _applied: tuple[str, ...] = field(default=(), init=False)

    def add(self, fault: Fault) -> None:
        self.faults[fault.id] = fault

    def clear(self, fault_id: str, t_s: float) -> bool:
        """End fault ``fault_id`` at ``t_s``; False if there is no such active fault."""
        f = self.faults.get(fault_id)
        if f is None or not f.active(t_s):
            return False
        f.end_s = t_s
        return True

    def clear_all(self, t_s: float) -> int:
        return sum(self.clear(fid, t_s) for fid in list(self.faults))

    def active(self, t_s: float, seam: Seam | None = None) -> list[Fault]:
        return [f for f in self.faults.values() if f.active(t_s) and (seam is None or f.seam is seam)]

    def count(self, t_s: float) -> int:
        return sum(1 for f in self.faults.values() if f.active(t_s))

    def coefficients(self, t_s: float) -> np.ndarray | None:
        """New coefficients if the active pneumatic faults changed since the last call, else None."""
        active = self.active(t_s, Seam.PARAMETERS)
        ids = tuple(f.id for f in active)
        if ids == self._applied:
            return None
        self._applied = ids
        c = self.base_coefficients.copy()
        for f in active:
            f.obj.apply(c)
        return c

    def sensors(self, readings: Readings, t_s: float) -> tuple[Readings, dict[str, Indication]]:
        """Readings after the active sensor faults, and the sensors sending an indication instead."""
        active = self.active(t_s, Seam.SENSORS)
        if not active:
            return readings, {}
        out = dict(readings)
        shown: dict[str, Indication] = {}

        def run(faults: list[Fault]) -> None:
            for f in faults:
                name = f.params["sensor"]
                if name in shown:
                    continue
                value = f.obj.apply(out[name], t_s, f.start_s)
                if isinstance(value, Indication):
                    shown[name] = value
                else:
                    out[name] = value

        run([f for f in active if f.params["sensor"] != APPLICATION])
        # The application pressure is the highest chamber reading, as the ECU computes it from its sensors.
        chambers = [out[s] for s in CHAMBER_SENSORS if s not in shown and math.isfinite(out[s])]
        out[APPLICATION] = max(chambers) if chambers else readings[APPLICATION]
        run([f for f in active if f.params["sensor"] == APPLICATION])
        return out, shown

    def _frames(self, seam: Seam, frames: list[can.Message], frame: int, t_s: float) -> list[can.Message]:
        for f in self.faults.values():
            if f.seam is not seam:
                continue
            frames = f.obj.apply(frames, frame) if f.active(t_s) else f.obj.idle(frames, frame)
        return frames

    def incoming(self, frames: list[can.Message], frame: int, t_s: float) -> list[can.Message]:
        return self._frames(Seam.DEMAND, frames, frame, t_s)

    def outgoing(self, frames: list[can.Message], frame: int, t_s: float) -> list[can.Message]:
        return self._frames(Seam.FRAMES, frames, frame, t_s)
