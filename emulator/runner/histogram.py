"""Period statistics in fixed memory: a histogram of |period - nominal| at 1 µs resolution.

A rig runs overnight: keeping every send time would grow by 8 bytes a
frame, 70 MB a day. The histogram has a bin per microsecond up to
``span_ns`` (100 ms: 800 kB) and one overflow bin beyond it; the maximum and
the count are exact, the percentiles exact to the bin (1 µs).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

RESOLUTION_NS = 1_000
SPAN_NS = 100_000_000


@dataclass
class DeviationHistogram:
    resolution_ns: int = RESOLUTION_NS
    span_ns: int = SPAN_NS
    count: int = 0
    max_ns: int = 0
    _bins: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self._bins = np.zeros(self.span_ns // self.resolution_ns + 1, dtype=np.int64)  # the last: overflow

    def record(self, deviation_ns: int) -> None:
        d = abs(deviation_ns)
        self._bins[min(d // self.resolution_ns, len(self._bins) - 1)] += 1
        self.count += 1
        if d > self.max_ns:
            self.max_ns = d

    def percentile_ms(self, q: float) -> float:
        """The deviation below which ``q`` percent of the periods lie [ms] (the upper edge of its bin;
        the exact maximum for q = 100 or a value in the overflow bin)."""
        if self.count == 0:
            return float("nan")
        rank = max(1, int(np.ceil(q / 100.0 * self.count)))
        k = int(np.searchsorted(np.cumsum(self._bins), rank))
        if k >= len(self._bins) - 1 or q >= 100.0:
            return self.max_ns / 1e6
        return min((k + 1) * self.resolution_ns, self.max_ns) / 1e6
