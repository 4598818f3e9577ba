"""The driver of the testers on the bus: the truth messages in, DRIVER_INPUT out (docs/bus.md).

A client of the ECU as the reference ABS is: for each frame it reads where the truck is from the
ECU's truth messages (EMULATOR_TRUTH's speed, EMULATOR_TRUTH_PLANE's heading and side slip,
EMULATOR_TRUTH_POSITION's X and Y, at their resolution), steers as :mod:`emulator.testers.driver`
does, and answers with DRIVER_INPUT; with a speed hold it works the accelerator in it too (the
hold's PI on the truth's speed). A driving simulator on the bus does the same.
"""

from __future__ import annotations

import math

import can
import cantools
import numpy as np

from emulator.bus import dbc, e2e, j1939
from emulator.bus.tester import SteeringSender
from emulator.model.states import N_STATES, S
from emulator.model.units import KMH_PER_MPS
from emulator.testers.driver import Driver, hold_step

TRUTH = ("EMULATOR_TRUTH", "EMULATOR_TRUTH_PLANE", "EMULATOR_TRUTH_POSITION")


class DriverClient:
    """``driver`` steering from the truth on the bus; ``answer_frame(k, received)`` -> [DRIVER_INPUT]."""

    def __init__(
        self, db: cantools.database.can.Database, driver: Driver, hold_mps: np.ndarray | None = None
    ) -> None:
        """``hold_mps``: the speed hold's set point per frame [m/s] [P-9] (the last held on); with it
        the driver works the accelerator too, from the truth's speed."""
        self.driver = driver
        self.hold_mps = hold_mps
        self.accelerator_pct = 0.0
        self.frame_s = dbc.frame_ms(db) / 1e3
        self._messages = {j1939.pgn_key(dbc.message(db, n).frame_id): dbc.message(db, n) for n in TRUTH}
        self._truth: dict[str, float] = {}
        self._y = np.zeros(N_STATES)
        self.sender = SteeringSender(db)

    def _take(self, msg: can.Message) -> None:
        if not msg.is_extended_id:
            return
        m = self._messages.get(j1939.pgn_key(msg.arbitration_id))
        if m is None:
            return
        data = bytes(msg.data)
        if len(data) == m.length and e2e.crc_ok(data):
            self._truth.update(m.decode(data, decode_choices=False))

    def answer_frame(self, frame: int, received: list[can.Message]) -> list[can.Message]:
        """The DRIVER_INPUT for frame ``frame``, steered from the truth among ``received``."""
        for msg in received:
            self._take(msg)
        t = self._truth
        if {"VehicleSpeed", "Heading", "SideSlip", "X", "Y"} <= t.keys():
            v = t["VehicleSpeed"] / KMH_PER_MPS
            beta = math.radians(t["SideSlip"])
            y = self._y
            y[S.vx], y[S.vy] = v, v * math.tan(beta) if abs(beta) < math.pi / 2 else 0.0
            y[S.psi], y[S.X], y[S.Y] = math.radians(t["Heading"]), t["X"], t["Y"]
            self.driver.step(y, self.frame_s)
            if self.hold_mps is not None and len(self.hold_mps):
                target = float(self.hold_mps[min(frame, len(self.hold_mps) - 1)])
                d = self.driver
                self.accelerator_pct = hold_step(d.state, d.settings_array, v, target, False, self.frame_s)
        return [self.sender.driving(self.driver.steering_wheel_deg, self.accelerator_pct)]
