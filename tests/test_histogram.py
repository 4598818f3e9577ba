"""The loop's period statistics in fixed memory: percentiles exact to the microsecond, memory flat."""

from __future__ import annotations

import numpy as np

from emulator.runner.histogram import DeviationHistogram
from emulator.runner.realtime import LoopStats


def test_percentiles_agree_with_numpy_to_the_bin():
    rng = np.random.default_rng(7)
    dev_ns = np.abs(rng.normal(0, 50_000, size=20_000)).astype(np.int64)
    dev_ns[:3] = [250_000_000, 90_000_000, 1]  # one beyond the span, one near its end
    h = DeviationHistogram()
    for d in dev_ns:
        h.record(int(d))
    for q in (50, 99, 99.9):
        exact = np.percentile(dev_ns, q, method="inverted_cdf") / 1e6
        assert exact <= h.percentile_ms(q) <= exact + 0.001  # the bin's upper edge, 1 µs wide
    assert h.percentile_ms(100) == dev_ns.max() / 1e6 and h.count == len(dev_ns)


def test_the_loop_statistics_do_not_grow():
    stats = LoopStats(period_ns=10_000_000)
    before = stats.deviations._bins.nbytes
    t = 0
    for k in range(100_000):
        t += 10_000_000 + (k % 7) * 1_000
        stats.sent_at(t)
    assert stats.deviations._bins.nbytes == before and stats.deviations.count == 99_999
    assert stats.deviations.percentile_ms(100) == 0.006
    assert not any(isinstance(v, list) for v in vars(stats).values())  # nothing kept per frame
