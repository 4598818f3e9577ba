"""Roll-over as an end of the run (docs/model.md, The vehicle in the plane): both wheels of one side
off the ground for :data:`HOLD_S` and the truck has rolled over. The model would run on with those
wheels at no load, which no truck does; a run reports where and when, and ends, as a stop ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Both inner wheels lifted for this long: rolled over [s] (docs/model.md [P-8]).
HOLD_S = 0.2


@dataclass
class RollOverWatch:
    """Counts the frames both wheels of one side have been off the ground, across calls."""

    frame_s: float
    hold_s: float = HOLD_S
    _left: int = 0
    _right: int = 0

    @property
    def frames_needed(self) -> int:
        return max(1, round(self.hold_s / self.frame_s))

    def update(self, fz: tuple[float, float, float, float] | np.ndarray) -> bool:
        """One row's normal loads (fl, fr, rl, rr) [N]: True on the row the truck counts as rolled over."""
        return self.update_lifted((fz[0] == 0.0, fz[1] == 0.0, fz[2] == 0.0, fz[3] == 0.0))

    def update_lifted(self, lifted: tuple[bool, bool, bool, bool]) -> bool:
        """One row's lifts (fl, fr, rl, rr): True on the row the truck counts as rolled over."""
        self._left = self._left + 1 if lifted[0] and lifted[2] else 0
        self._right = self._right + 1 if lifted[1] and lifted[3] else 0
        return max(self._left, self._right) == self.frames_needed

    @property
    def side(self) -> str:
        """The side whose wheels are off the ground (the inner one of the turn)."""
        return "left" if self._left >= self._right else "right"

    def first(self, fz: np.ndarray) -> int | None:
        """Rows of normal loads (rows x 4): the index of the row the truck counts as rolled over, or None."""
        for k in range(len(fz)):
            if self.update(fz[k]):
                return k
        return None


def report(t_s: float, v_kmh: float, x_m: float, y_m: float, side: str) -> str:
    """The line a run ends with when the truck rolled over."""
    return (
        f"rolled over at {t_s:.2f} s (both {side} wheels off the ground for {HOLD_S:g} s): "
        f"{v_kmh:.1f} km/h at X {x_m:.1f} m, Y {y_m:.1f} m; the run ends"
    )
