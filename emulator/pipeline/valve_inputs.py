"""Where the modulators' inputs of a frame come from, offline: a timeline, or a client in process.

A :class:`ValveSource` answers, for frame n, each wheel's command bits (1 B,
2 I, 4 E; docs/model.md, Modulator) and pressure setpoint [kPa gauge, None:
the bits apply]. On the bus (VALVE_COMMANDS, PRESSURE_DEMAND) a decoder is
the source; offline it is a scenario's timeline or an in-process client such
as the reference ABS, which sets the next frame's commands from this frame's
readings (:class:`HeldCommands`): the same one frame of latency as on the bus.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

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


@dataclass
class Timeline:
    """Per-frame inputs known ahead (a CSV of commands, setpoint breakpoints): arrays of one row
    per frame; NaN setpoints mean none. Past the last row, the last row holds."""

    bits: np.ndarray  # (n, 4) int
    setpoints_kpa: np.ndarray  # (n, 4) float, NaN: none
    _rows: list[tuple[Bits, Setpoints]] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._rows = [
            (tuple(int(b) for b in bits), tuple(None if np.isnan(x) else float(x) for x in sp))  # type: ignore[misc]
            for bits, sp in zip(self.bits, self.setpoints_kpa, strict=True)
        ]

    def at(self, n: int) -> tuple[Bits, Setpoints]:
        return self._rows[min(n, len(self._rows) - 1)]
