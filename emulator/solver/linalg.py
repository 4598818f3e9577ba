"""Dense LU with partial pivoting, in place, for the small Newton matrices of the solver."""

from __future__ import annotations

from emulator.kernel import kernel


@kernel
def lu_factor(a, piv) -> bool:
    """Factor ``a`` (n x n) in place into L (unit lower) and U; ``piv`` gets the row swaps.

    Returns False if ``a`` is singular to working precision.
    """
    n = a.shape[0]
    for k in range(n):
        p = k
        big = abs(a[k, k])
        for i in range(k + 1, n):
            v = abs(a[i, k])
            if v > big:
                big, p = v, i
        piv[k] = p
        if big == 0.0:
            return False
        if p != k:
            for j in range(n):
                a[k, j], a[p, j] = a[p, j], a[k, j]
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            lik = a[i, k] * inv
            if lik != 0.0:
                a[i, k] = lik
                for j in range(k + 1, n):
                    a[i, j] -= lik * a[k, j]
            else:
                a[i, k] = 0.0
    return True


@kernel
def lu_solve(lu, piv, b) -> None:
    """Solve ``A x = b`` in place in ``b`` with the factors of :func:`lu_factor`."""
    n = lu.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= lu[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(i + 1, n):
            s -= lu[i, j] * b[j]
        b[i] = s / lu[i, i]
