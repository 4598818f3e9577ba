"""LU of the Newton matrix on its fixed sparsity: symbolic once in Python, numeric compiled.

The Newton matrix E = I/(h gamma) - J has the Jacobian's pattern (plus the
diagonal), which the model fixes. In reverse Cuthill-McKee order its LU
factors have 126 nonzeros for 36 states (7 fill-ins) and the factorization
costs 67 multiply-adds, against about 15,000 for a dense LU. The matrix is
kept in dense storage in that order; the loops visit only the structural
nonzeros. There are no row exchanges: a pivot cancelled below
PIVOT_CANCELLATION of its original value makes :func:`factor` refuse, and
the caller falls back to the dense pivoted LU of :mod:`emulator.solver.linalg`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import reverse_cuthill_mckee

from emulator.kernel import kernel
from emulator.solver.packed import pack

#: Refuse the pivot-free LU if a pivot has shrunk below this fraction of its original diagonal entry.
#: (Large entries below the diagonal are harmless when elimination only adds to the pivots, as for
#: the rods on their covers, where partial pivoting would swap for nothing; cancellation is what
#: makes a pivot-free LU unstable.)
PIVOT_CANCELLATION = 1e-2


def _csr(lists: list[list[int]]) -> tuple[np.ndarray, np.ndarray]:
    ptr = np.cumsum([0] + [len(x) for x in lists]).astype(np.int64)
    idx = np.array([j for x in lists for j in x], dtype=np.int64)
    return ptr, idx


@dataclass(frozen=True)
class Symbolic:
    """Order and fill pattern of the factors; index lists the numeric phase walks."""

    perm: np.ndarray  # position ip holds state perm[ip]
    fill: np.ndarray  # boolean pattern of L + U in that order
    entries_ptr: np.ndarray  # row ip: columns jp of the pattern of L + U (fill included)
    entries: np.ndarray
    below_ptr: np.ndarray  # pivot k: rows i > k with L[i, k] != 0
    below: np.ndarray
    right_ptr: np.ndarray  # pivot k: columns j > k with U[k, j] != 0
    right: np.ndarray
    lower_ptr: np.ndarray  # row i: columns j < i of L (forward substitution)
    lower: np.ndarray
    upper_ptr: np.ndarray  # row i: columns j > i of U (back substitution)
    upper: np.ndarray
    dense_ptr: np.ndarray  # row ip: every column, for the dense fallback's :func:`load`
    dense: np.ndarray
    multiply_adds: int

    def packed(self, unrolled: np.ndarray) -> np.ndarray:
        """The index lists in one array (:mod:`.packed`), in the order of rodas.LI_*; ``unrolled``
        is [1] if :mod:`.lu_unrolled` serves this pattern, else [0]."""
        return pack(
            (
                self.perm,
                self.entries_ptr,
                self.entries,
                self.below_ptr,
                self.below,
                self.right_ptr,
                self.right,
                self.lower_ptr,
                self.lower,
                self.upper_ptr,
                self.upper,
                self.dense_ptr,
                self.dense,
                unrolled,
            )
        )


def symbolic(pattern: np.ndarray, last: int = 0, first: tuple[int, ...] = ()) -> Symbolic:
    """Order the pattern (reverse Cuthill-McKee over the states before the ``last`` ones; the
    ``first`` states, which must be among those last, before it all) and find the fill of its
    pivot-free LU.

    The drive's and the air supply's states go last: ordered in with the rest, those nearly
    isolated rows move where the ordering starts, and the brake's rows no longer come in the brake
    block's own order (an idle frame's block LU, :attr:`Structure.brake_lu`, would then round
    otherwise than the whole's). A quadrature nothing depends on (the signed travel) goes first:
    its column is empty, so it fills nothing there, where last its row would take the fill of every
    row it depends on."""
    n = pattern.shape[0]
    p = pattern | np.eye(n, dtype=bool)
    head = p[: n - last, : n - last]
    trailing = [i for i in range(n - last, n) if i not in first]
    perm = np.concatenate(
        [
            np.array(first, dtype=np.int64),
            reverse_cuthill_mckee(csr_matrix((head | head.T).astype(np.int8)), symmetric_mode=True),
            np.array(trailing, dtype=np.int64),
        ]
    ).astype(np.int64)
    a = p[np.ix_(perm, perm)].copy()
    work = 0
    for k in range(n):
        rows = np.flatnonzero(a[k + 1 :, k]) + k + 1
        cols = np.flatnonzero(a[k, k + 1 :]) + k + 1
        work += len(rows) * len(cols)
        for i in rows:
            a[i, cols] = True
    entries = _csr([list(np.flatnonzero(a[i])) for i in range(n)])
    below = _csr([list(np.flatnonzero(a[k + 1 :, k]) + k + 1) for k in range(n)])
    right = _csr([list(np.flatnonzero(a[k, k + 1 :]) + k + 1) for k in range(n)])
    lower = _csr([list(np.flatnonzero(a[i, :i])) for i in range(n)])
    upper = _csr([list(np.flatnonzero(a[i, i + 1 :]) + i + 1) for i in range(n)])
    dense = _csr([list(range(n)) for _ in range(n)])
    return Symbolic(perm, a, *entries, *below, *right, *lower, *upper, *dense, multiply_adds=work)


@kernel
def load(jac, fac, perm, entries_ptr, entries, e) -> None:
    """e <- fac I - J on the entries listed per row (the factors' pattern, or every column),
    rows and columns in the order ``perm``."""
    n = jac.shape[0]
    for ip in range(n):
        i = perm[ip]
        for q in range(entries_ptr[ip], entries_ptr[ip + 1]):
            jp = entries[q]
            e[ip, jp] = -jac[i, perm[jp]]
        e[ip, ip] += fac


@kernel
def factor(e, below_ptr, below, right_ptr, right, diag0) -> bool:
    """Pivot-free LU of ``e`` in place on the symbolic pattern; False if a pivot was cancelled.

    The diagonal holds the pivots' reciprocals, so that :func:`solve` multiplies instead of dividing.
    """
    n = e.shape[0]
    for k in range(n):
        diag0[k] = abs(e[k, k])
    for k in range(n):
        pivot = e[k, k]
        if pivot == 0.0 or abs(pivot) < PIVOT_CANCELLATION * diag0[k]:
            return False
        inv = 1.0 / pivot
        e[k, k] = inv
        for q in range(below_ptr[k], below_ptr[k + 1]):
            i = below[q]
            lik = e[i, k] * inv
            e[i, k] = lik
            for r in range(right_ptr[k], right_ptr[k + 1]):
                j = right[r]
                e[i, j] -= lik * e[k, j]
    return True


@kernel
def solve(e, lower_ptr, lower, upper_ptr, upper, b) -> None:
    """Solve with the factors of :func:`factor` (reciprocal pivots), in place, ``b`` in the factor order."""
    n = e.shape[0]
    for i in range(n):
        s = b[i]
        for q in range(lower_ptr[i], lower_ptr[i + 1]):
            s -= e[i, lower[q]] * b[lower[q]]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for q in range(upper_ptr[i], upper_ptr[i + 1]):
            s -= e[i, upper[q]] * b[upper[q]]
        b[i] = s * e[i, i]
