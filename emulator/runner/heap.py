"""Keeping the garbage collector off the hot path of a timed loop."""

from __future__ import annotations

import gc


def settle() -> None:
    """Collect once, then move every object alive now out of the collector's view.

    After start-up the heap holds numba, scipy and matplotlib: a full
    collection walking it took about 30 ms here, in the middle of a 10 ms
    frame. Frozen objects are never scanned again, so later collections
    only walk what the loop itself allocates.
    """
    gc.collect()
    gc.freeze()
