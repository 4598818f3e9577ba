"""Index lists packed into one array for the compiled code."""

from __future__ import annotations

import numpy as np

from emulator.solver.packed import pack, part


def test_each_list_comes_back_as_it_went_in():
    lists = [np.array([3, 1, 4]), np.array([], dtype=np.int64), np.arange(7), np.array([-2])]
    packed = pack(lists)
    assert packed.dtype == np.int64 and len(packed) == 2 + len(lists) + sum(len(x) for x in lists)
    for k, x in enumerate(lists):
        assert part(packed, k).tolist() == x.tolist()
