"""Integer index lists for compiled code, packed into one int64 array.

Compiled functions that take a tuple of many arrays pay for each array at
every call (numba passes and reference-counts them one by one), which in the
integrator's inner loop cost more than the arithmetic. One array holding a
header of offsets and then the lists costs one argument; :func:`part` cuts
list ``k`` out of it as a view.

Layout: ``packed[0] = n``; ``packed[1 + k]`` is the offset of list ``k``
(k = 0..n, the last being the total length); the lists follow the header.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from emulator.kernel import kernel


def pack(lists: Sequence[np.ndarray]) -> np.ndarray:
    """One int64 array holding ``lists`` in order, readable with :func:`part`."""
    n = len(lists)
    sizes = [len(x) for x in lists]
    offsets = np.cumsum([n + 2, *sizes])
    out = np.empty(int(offsets[-1]), dtype=np.int64)
    out[0] = n
    out[1 : n + 2] = offsets
    for k, x in enumerate(lists):
        out[offsets[k] : offsets[k + 1]] = np.asarray(x, dtype=np.int64)
    return out


@kernel
def part(packed, k):
    """List ``k`` of ``packed`` (a view)."""
    return packed[packed[1 + k] : packed[2 + k]]


@kernel(inline="always")
def first(packed, k):
    """The first entry of list ``k`` of ``packed``, read without cutting a view (a view takes and
    drops a reference count: in a per-step path, an atomic operation each time)."""
    return packed[packed[1 + k]]
