"""Progress bars of the long commands: on a terminal only, and only for what takes a while."""

from __future__ import annotations

import sys
import time
from typing import Any

from tqdm import tqdm

#: A bar shows once its work has taken this long [s]: a quick run prints nothing.
DELAY_S = 1.0


def bar(iterable: Any = None, **kwargs: Any) -> tqdm:
    """A tqdm bar on stderr that stays off when stderr is not a terminal (a pipe, a CI log: no
    carriage-return updates there) and shows after DELAY_S, gone when done; ``kwargs`` as tqdm's."""
    options: dict[str, Any] = {"delay": DELAY_S, "leave": False, "disable": None}
    return tqdm(iterable, **(options | kwargs))


#: A run says how long it will take once it has run this long [s] ...
ESTIMATE_AFTER_S = 1.0
#: ... if what is left would take longer than this [s].
ESTIMATE_ABOVE_S = 10.0


class WallEstimate:
    """One line on stderr, on a terminal or not, once a long run has run ESTIMATE_AFTER_S: its speed
    and the wall time it will take in all, if that is more than ESTIMATE_ABOVE_S."""

    def __init__(self, n_frames: int, frame_s: float, what: str) -> None:
        self.n_frames, self.frame_s, self.what = n_frames, frame_s, what
        self.done = 0
        self.said = False
        self._t0 = time.perf_counter()

    def update(self, frames: int) -> None:
        self.done += frames
        elapsed = time.perf_counter() - self._t0
        if self.said or elapsed < ESTIMATE_AFTER_S or not self.done:
            return
        self.said = True
        total = elapsed * self.n_frames / self.done
        if total - elapsed > ESTIMATE_ABOVE_S:
            speed = self.done * self.frame_s / elapsed
            print(
                f"{self.what}: {self.n_frames * self.frame_s:g} s of simulated time at about {speed:.0f}x "
                f"real time: about {duration_text(total)} of wall time",
                file=sys.stderr,
                flush=True,
            )


def duration_text(seconds: float) -> str:
    """``seconds`` as a person reads it: 42 s, 12 min, 3.5 h, 2.1 days."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"
