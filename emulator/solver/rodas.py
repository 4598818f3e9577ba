"""RODAS4: a stiffly accurate, L-stable Rosenbrock method of order 4(3), advancing one frame.

Coefficients and step-size control of Hairer & Wanner, *Solving Ordinary
Differential Equations II* (2nd ed., Springer 1996), section IV.7, code
RODAS, in its implementation form: with E = I/(h gamma) - J, stage i solves
E k_i = f(y + sum_j a_ij k_j) + (1/h) sum_j c_ij k_j; the embedded (order 3)
solution is the argument of stage 6 and the error estimate is k_6. The
model is autonomous within a frame (the input is held), so no df/dt terms.
``tests/test_rodas_tableau.py`` checks the order conditions of these numbers.

The whole frame runs compiled: the right-hand side, its colored Jacobian,
the LU and the stages, with no Python on the way.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from emulator.model.rhs import rhs
from emulator.solver.jacobian import fd_jacobian
from emulator.solver.linalg import lu_factor, lu_solve

GAMMA = 0.25
A21 = 1.544
A31, A32 = 0.9466785280815826, 0.2557011698983284
A41, A42, A43 = 3.314825187068521, 2.896124015972201, 0.9986419139977817
A51, A52, A53, A54 = 1.221224509226641, 6.019134481288629, 12.53708332932087, -0.687886036105895
C21 = -5.6688
C31, C32 = -2.430093356833875, -0.2063599157091915
C41, C42, C43 = -0.1073529058151375, -9.594562251023355, -20.47028614809616
C51, C52, C53, C54 = 7.496443313967647, -10.24680431464352, -33.99990352819905, 11.7089089320616
C61, C62, C63, C64, C65 = (
    8.083246795921522,
    -7.981132988064893,
    -31.52159432874371,
    16.31930543123136,
    -6.058818238834054,
)

# Step-size control of RODAS (Hairer & Wanner): h_new = h / fac,
# fac = clip(err^(1/4) / SAFE, FAC_MIN, FAC_MAX), with Gustafsson's predictive controller:
# a step grows by at most 6x and shrinks by at most 5x.
SAFE = 0.9
FAC_MIN = 1.0 / 6.0
FAC_MAX = 5.0
ORDER_EXP = 0.25
ERR_ACC_FLOOR = 1e-2
#: A step that would land within this fraction of the frame end is stretched to land on it.
LANDING_SLACK = 1e-9

# Status codes of advance()
OK = 0
STEP_TOO_SMALL = 1
TOO_MANY_STEPS = 2

# Slots of the persistent controller state ``ctl``
CTL_H = 0  # step size proposed for the next step [s]
CTL_H_ACC = 1  # last accepted step [s]
CTL_ERR_ACC = 2  # its error norm
CTL_N_ACC = 3  # accepted steps so far
N_CTL = 4

# Slots of the per-frame statistics ``stats``
ST_ACCEPTED = 0
ST_REJECTED = 1
ST_RHS = 2
ST_JAC = 3
ST_FORCED = 4  # steps accepted at the floor step size despite an error norm > 1
N_STATS = 5

# Rows of the work matrix ``wv`` (n_work x n)
W_F0, W_K1, W_K2, W_K3, W_K4, W_K5, W_K6, W_YT, W_DY, W_YW, W_FW, W_DELTA, W_YNEW = range(13)
N_WORK = 13


@njit(cache=True)
def _stage_rhs(e_lu, piv, dy, acc, inv_h, kout) -> None:
    """k = E^-1 (dy + acc / h); ``acc`` is sum_j c_ij k_j."""
    for i in range(dy.shape[0]):
        kout[i] = dy[i] + acc[i] * inv_h
    lu_solve(e_lu, piv, kout)


@njit(cache=True)
def _attempt(y, yh, c, h, jac, e_lu, piv, wv, atol, rtol) -> float:
    """One RODAS4 step of size ``h`` from ``y``; the result in wv[W_YNEW]. Returns the error norm."""
    n = y.shape[0]
    f0, k1, k2, k3, k4, k5, k6 = (
        wv[W_F0],
        wv[W_K1],
        wv[W_K2],
        wv[W_K3],
        wv[W_K4],
        wv[W_K5],
        wv[W_K6],
    )
    yt, dy, acc, ynew = wv[W_YT], wv[W_DY], wv[W_FW], wv[W_YNEW]
    fac = 1.0 / (h * GAMMA)
    for i in range(n):
        for j in range(n):
            e_lu[i, j] = -jac[i, j]
        e_lu[i, i] += fac
    if not lu_factor(e_lu, piv):
        return math.inf
    inv_h = 1.0 / h

    k1[:] = f0
    lu_solve(e_lu, piv, k1)

    for i in range(n):
        yt[i] = y[i] + A21 * k1[i]
        acc[i] = C21 * k1[i]
    rhs(yt, yh, c, dy)
    _stage_rhs(e_lu, piv, dy, acc, inv_h, k2)

    for i in range(n):
        yt[i] = y[i] + A31 * k1[i] + A32 * k2[i]
        acc[i] = C31 * k1[i] + C32 * k2[i]
    rhs(yt, yh, c, dy)
    _stage_rhs(e_lu, piv, dy, acc, inv_h, k3)

    for i in range(n):
        yt[i] = y[i] + A41 * k1[i] + A42 * k2[i] + A43 * k3[i]
        acc[i] = C41 * k1[i] + C42 * k2[i] + C43 * k3[i]
    rhs(yt, yh, c, dy)
    _stage_rhs(e_lu, piv, dy, acc, inv_h, k4)

    for i in range(n):
        yt[i] = y[i] + A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]
        acc[i] = C51 * k1[i] + C52 * k2[i] + C53 * k3[i] + C54 * k4[i]
    rhs(yt, yh, c, dy)
    _stage_rhs(e_lu, piv, dy, acc, inv_h, k5)

    for i in range(n):
        yt[i] += k5[i]  # the embedded solution of order 3
        acc[i] = C61 * k1[i] + C62 * k2[i] + C63 * k3[i] + C64 * k4[i] + C65 * k5[i]
    rhs(yt, yh, c, dy)
    _stage_rhs(e_lu, piv, dy, acc, inv_h, k6)

    err = 0.0
    for i in range(n):
        ynew[i] = yt[i] + k6[i]
        sk = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
        err += (k6[i] / sk) ** 2
    err = math.sqrt(err / n)
    if not math.isfinite(err):
        return math.inf
    return err


@njit(cache=True)
def advance(
    y, yh, duration, c, ctl, stats, atol, rtol, typical, rel_step, h_floor, h_min, max_steps,
    n_pressures, group_ptr, group_cols, col_ptr, row_idx, jac, e_lu, piv, wv,
) -> int:  # fmt: skip
    """Advance ``y`` in place by ``duration`` [s] with the input ``yh`` held.

    ``ctl`` keeps the step-size controller between frames; ``stats`` gets
    this frame's accepted/rejected steps and rhs/Jacobian evaluations. A step
    is refused (and retried smaller) if its error norm exceeds 1 or if it
    would make one of the first ``n_pressures`` states (absolute pressures)
    non-positive. A finite step no longer than ``h_floor`` is accepted even
    with an error norm above 1 (counted in stats[ST_FORCED]): a discontinuous
    right-hand side, such as the paper's switching relay exhaust chattering
    in sliding mode, would otherwise shrink the step without end. Returns
    OK, or STEP_TOO_SMALL / TOO_MANY_STEPS with ``y`` at the last accepted point.
    """
    f0, ynew = wv[W_F0], wv[W_YNEW]
    for k in range(N_STATS):
        stats[k] = 0.0
    t = 0.0
    h = min(ctl[CTL_H], duration)
    need_jac = True
    rejected_last = False
    steps = 0
    while t < duration:
        if steps >= max_steps:
            return TOO_MANY_STEPS
        steps += 1
        remaining = duration - t
        landing = h >= remaining * (1.0 - LANDING_SLACK)
        h_step = remaining if landing else h
        if h_step < h_min:
            return STEP_TOO_SMALL
        if need_jac:
            rhs(y, yh, c, f0)
            fd_jacobian(
                y, yh, c, f0, group_ptr, group_cols, col_ptr, row_idx, typical, rel_step,
                jac, wv[W_YW], wv[W_FW], wv[W_DELTA],
            )  # fmt: skip
            stats[ST_RHS] += 1 + group_ptr.shape[0] - 1
            stats[ST_JAC] += 1
            need_jac = False
        err = _attempt(y, yh, c, h_step, jac, e_lu, piv, wv, atol, rtol)
        stats[ST_RHS] += 5
        for i in range(n_pressures):
            if ynew[i] <= 0.0:
                err = math.inf
        fac = min(FAC_MAX, max(FAC_MIN, (err**ORDER_EXP) / SAFE)) if err < math.inf else FAC_MAX
        h_new = h_step / fac
        forced = err > 1.0 and err < math.inf and h_step <= h_floor
        if forced:
            stats[ST_FORCED] += 1
            h_new = h_floor
        if err <= 1.0 or forced:
            if ctl[CTL_N_ACC] >= 1.0:  # Gustafsson's predictive controller
                fac_g = (ctl[CTL_H_ACC] / h_step) * (err * err / ctl[CTL_ERR_ACC]) ** ORDER_EXP / SAFE
                fac_g = min(FAC_MAX, max(FAC_MIN, fac_g))
                h_new = h_step / max(fac, fac_g)
            ctl[CTL_H_ACC] = h_step
            ctl[CTL_ERR_ACC] = max(ERR_ACC_FLOOR, err)
            ctl[CTL_N_ACC] += 1.0
            y[:] = ynew
            t = duration if landing else t + h_step
            if rejected_last:
                h_new = min(h_new, h_step)
            if landing:
                h_new = max(h_new, h)  # a step shortened to land is no reason to shrink
            h = min(h_new, duration)
            rejected_last = False
            need_jac = True
            stats[ST_ACCEPTED] += 1
        else:
            h = h_new
            rejected_last = True
            stats[ST_REJECTED] += 1
    ctl[CTL_H] = h
    return OK


def allocate_work(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Work arrays of :func:`advance` for ``n`` states: (jac, e_lu, piv, wv)."""
    return np.zeros((n, n)), np.zeros((n, n)), np.zeros(n, dtype=np.int64), np.zeros((N_WORK, n))
