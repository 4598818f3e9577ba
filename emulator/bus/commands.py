"""The EBS's commands to the modulators: ``VALVE_COMMANDS`` and ``PRESSURE_DEMAND`` decoded.

Each is an E2E-protected stream, judged as the brake demand is
(:mod:`emulator.bus.protected`), with its own timeout (default 100 ms). While
a stream's values are not in use (never received, timed out, resynchronising)
it falls back as a real EBS does: every solenoid de-energised, every setpoint
dropped, so that the pneumatic backup (the pedal) brakes. Per wheel, a
nonzero command pattern wins over a setpoint (docs/model.md, Modulator).

:class:`BusCommands` is the live pipeline's valve source
(:class:`emulator.bus.valve_inputs.ValveSource`): what was received up
to frame n acts over frame n.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import can
import cantools

from emulator.bus import dbc
from emulator.bus.protected import ProtectedConfig, ProtectedReceiver, Reason, StreamState
from emulator.bus.valve_inputs import DE_ENERGISED, NO_SETPOINTS, Bits, Setpoints

WHEELS = ("FL", "FR", "RL", "RR")
VALVES = "VALVE_COMMANDS"
PRESSURE = "PRESSURE_DEMAND"


@dataclass(frozen=True)
class CommandConfig(ProtectedConfig):
    """The checks of VALVE_COMMANDS and PRESSURE_DEMAND (the same for both)."""


class ValveCommandReceiver(ProtectedReceiver):
    """VALVE_COMMANDS: the three solenoid bits of each wheel (1 B, 2 I, 4 E)."""

    def __init__(self, db: cantools.database.can.Database, config: ProtectedConfig, frame_ms: int) -> None:
        super().__init__(
            db,
            VALVES,
            tuple(f"Valves{w}" for w in WHEELS),
            config.e2e_config(frame_ms),
            config.allowed_sources,
        )

    def bits(self, frame: int) -> Bits:
        if not self.in_use(frame):
            return DE_ENERGISED
        a, b, c, d = self.raw
        return a, b, c, d


class PressureDemandReceiver(ProtectedReceiver):
    """PRESSURE_DEMAND: each wheel's chamber pressure setpoint [kPa gauge]; not available: pass."""

    def __init__(self, db: cantools.database.can.Database, config: ProtectedConfig, frame_ms: int) -> None:
        super().__init__(
            db,
            PRESSURE,
            tuple(f"Setpoint{w}" for w in WHEELS),
            config.e2e_config(frame_ms),
            config.allowed_sources,
            not_available=True,
        )

    def setpoints(self, frame: int) -> Setpoints:
        if not self.in_use(frame):
            return NO_SETPOINTS
        return self.decoded(0), self.decoded(1), self.decoded(2), self.decoded(3)


@dataclass
class BusCommands:
    """Both command streams, as the valve source of a live ECU."""

    db: cantools.database.can.Database
    config: CommandConfig = field(default_factory=CommandConfig)
    frame_ms: int = 0

    def __post_init__(self) -> None:
        self.frame_ms = self.frame_ms or dbc.frame_ms(self.db)
        self.valves = ValveCommandReceiver(self.db, self.config, self.frame_ms)
        self.pressure = PressureDemandReceiver(self.db, self.config, self.frame_ms)
        self.streams: tuple[ProtectedReceiver, ...] = (self.valves, self.pressure)
        self._states = [StreamState.NEVER, StreamState.NEVER]

    def handles(self, msg: can.Message) -> ProtectedReceiver | None:
        """The receiver of ``msg``, if it is a command frame."""
        for s in self.streams:
            if s.handles(msg):
                return s
        return None

    def at(self, n: int) -> tuple[Bits, Setpoints]:
        return self.valves.bits(n), self.pressure.setpoints(n)

    def transitions(self, n: int) -> list[str]:
        """What changed in the streams' states at frame ``n`` (for the event log), once each."""
        out = []
        for i, s in enumerate(self.streams):
            state = s.state(n)
            if state is not self._states[i]:
                if state is StreamState.TIMED_OUT:
                    out.append(f"{s.message.name} timed out: its wheels fall back to the pneumatic backup")
                elif state is StreamState.VALID:
                    out.append(f"{s.message.name} valid: under electronic control")
                self._states[i] = state
        return out


def electronic(bits: Bits, setpoints: Setpoints) -> tuple[bool, bool, bool, bool]:
    """Which wheels are under electronic control: a nonzero pattern, or a setpoint."""
    a, b, c, d = (bits[i] != 0 or setpoints[i] is not None for i in range(4))
    return a, b, c, d


__all__ = ["BusCommands", "CommandConfig", "Reason", "StreamState", "electronic"]
