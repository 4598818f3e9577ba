"""The driver's inputs from the bus: ``DRIVER_INPUT`` decoded (docs/bus.md, The driver on the bus).

A driver node (a test tool, a driving simulator; not the EBS, which reads the steering angle in
VDC2 and never sets it) sends the steering-wheel angle and the accelerator pedal every 10 ms. The
stream is judged as the brake demand is (:mod:`emulator.bus.protected`: source, length, CRC, range,
alive counter), with its own timeout (default 100 ms). While no frame is in use (never received,
timed out, resynchronising) the driver's hands are off and the wheel stays where it was (the last
angle used, 0 before the first), and the foot is off the accelerator (0 %).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cantools

from emulator.bus import dbc
from emulator.bus.protected import ProtectedConfig, ProtectedReceiver

DRIVER_INPUT = "DRIVER_INPUT"
#: The driver node's source address (J1939's off-board service tool #1: a test tool).
DRIVER_SOURCE_ADDRESS = 0xF9


@dataclass(frozen=True)
class DriverConfig(ProtectedConfig):
    """The checks of DRIVER_INPUT."""


class DriverInputReceiver(ProtectedReceiver):
    """DRIVER_INPUT: the steering-wheel angle [deg], positive to the left, and the accelerator [%]."""

    def __init__(
        self, db: cantools.database.can.Database, config: ProtectedConfig, frame_ms: int = 0
    ) -> None:
        super().__init__(
            db,
            DRIVER_INPUT,
            ("SteeringWheelAngle", "AcceleratorPedal"),
            config.e2e_config(frame_ms or dbc.frame_ms(db)),
            config.allowed_sources,
        )
        self._held_deg = 0.0

    def steering_wheel_rad(self, frame: int) -> float:
        """The steering-wheel angle over frame ``frame`` [rad]: the stream's while in use, else held."""
        if self.in_use(frame):
            value = self.decoded(0)
            if value is not None:
                self._held_deg = value
        return math.radians(self._held_deg)

    def accelerator_pct(self, frame: int) -> float:
        """The accelerator over frame ``frame`` [%]: the stream's while in use, else released (0)."""
        if self.in_use(frame):
            value = self.decoded(1)
            if value is not None:
                return value
        return 0.0
