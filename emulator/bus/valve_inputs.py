"""Where the modulators' inputs of a frame come from, offline: a timeline, or a client in process.

A :class:`ValveSource` answers, for frame n, each wheel's command bits (1 B,
2 I, 4 E; docs/model.md, Modulator) and pressure setpoint [kPa gauge, None:
the bits apply]. Offline it is a scenario's timeline
(:class:`emulator.scenario.runner.TimelineSource`) or an in-process client
such as the reference ABS, which sets the next frame's commands from this
frame's readings (:class:`HeldCommands`): the same one frame of latency as
on the bus, where a decoder of the commands will be the source.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

Bits = tuple[int, int, int, int]
Setpoints = tuple[float | None, float | None, float | None, float | None]
NO_SETPOINTS: Setpoints = (None, None, None, None)
DE_ENERGISED: Bits = (0, 0, 0, 0)


class ValveSource(Protocol):
    def at(self, n: int) -> tuple[Bits, Setpoints]:
        """The inputs held over frame ``n``."""
        ...


@dataclass
class HeldCommands:
    """The last commands a client set, held until it sets others."""

    bits: Bits = DE_ENERGISED
    setpoints: Setpoints = NO_SETPOINTS

    def at(self, n: int) -> tuple[Bits, Setpoints]:
        return self.bits, self.setpoints
