"""Decoding the brake demand with end-to-end checks, and the demand-timeout policy.

A ``BRAKE_DEMAND`` frame is judged as every E2E-protected stream is
(:mod:`emulator.bus.protected`): sender, DLC, CRC, range, then the alive
counter through the E2E state machine. A rejected frame is counted by reason
and the last good demand stays.

While the state machine holds no data in use (no demand yet, a timeout, a
lost sync being regained), the timeout policy applies: release (pedal 0) or
hold (the last demand used).
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import cantools

from emulator.bus import dbc
from emulator.bus.e2e_state import E2EConfig
from emulator.bus.protected import REJECTIONS, ProtectedConfig, ProtectedReceiver, Reason
from emulator.bus.protected import StreamState as DemandState

__all__ = ["REJECTIONS", "DemandConfig", "DemandReceiver", "DemandState", "Policy", "Reason", "Source"]


class Policy(StrEnum):
    RELEASE = "release"
    HOLD = "hold"


class Source(StrEnum):
    """Which message carries the demand."""

    BRAKE_DEMAND = "brake_demand"  # our DBC's E2E-protected frame
    EBC1 = "ebc1"  # J1939 EBC1 BrakePedalPosition (SPN 521), no counter or CRC


@dataclass(frozen=True)
class DemandConfig(ProtectedConfig):
    policy: Policy = Policy.RELEASE
    source: Source = Source.BRAKE_DEMAND

    def e2e_config(self, frame_ms: int) -> E2EConfig:
        config = super().e2e_config(frame_ms)
        if self.source is Source.EBC1:  # no counter: every frame that passes the checks is in sequence
            return E2EConfig(0, 1, self.e2e_window, self.e2e_max_errors, config.timeout_frames)
        return config


class DemandReceiver(ProtectedReceiver):
    """The demand side of the pipeline: frames in, pedal percent out."""

    def __init__(
        self, db: cantools.database.can.Database, config: DemandConfig | None = None, frame_ms: int = 0
    ) -> None:
        self.config = config or DemandConfig()
        #: The pipeline's frame [ms] (the DBC's), in which the timeout is counted.
        self.frame_ms = frame_ms or dbc.frame_ms(db)
        ebc1 = self.config.source is Source.EBC1
        super().__init__(
            db,
            "EBC1" if ebc1 else "BRAKE_DEMAND",
            ("BrakePedalPosition" if ebc1 else "PedalPosition",),
            self.config.e2e_config(self.frame_ms),
            self.config.allowed_sources,
            counter=not ebc1,
        )

    def pedal_pct(self, frame: int) -> float:
        """The demand to apply over frame ``frame`` [%]."""
        if self.machine.in_use(frame):
            return self.decoded(0) or 0.0
        if self.config.policy is Policy.HOLD and self.machine.last_used is not None:
            return self.decoded(0) or 0.0
        return 0.0
