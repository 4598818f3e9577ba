"""Index lists packed into one array for the compiled code."""

from __future__ import annotations

import numpy as np

from emulator.solver.packed import first, pack, part


def test_each_list_comes_back_as_it_went_in():
    lists = [np.array([3, 1, 4]), np.array([], dtype=np.int64), np.arange(7), np.array([-2])]
    packed = pack(lists)
    assert packed.dtype == np.int64 and len(packed) == 2 + len(lists) + sum(len(x) for x in lists)
    for k, x in enumerate(lists):
        assert part(packed, k).tolist() == x.tolist()


def test_first_reads_each_nonempty_lists_first_entry():
    lists = [np.array([3, 1, 4]), np.array([], dtype=np.int64), np.arange(5, 9), np.array([-2])]
    packed = pack(lists)
    assert [first(packed, k) for k in (0, 2, 3)] == [3, 5, -2]
