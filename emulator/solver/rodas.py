"""RODAS4: a stiffly accurate, L-stable Rosenbrock method of order 4(3), advancing one frame.

Coefficients and step-size control of Hairer & Wanner, *Solving Ordinary
Differential Equations II* (2nd ed., Springer 1996), section IV.7, code
RODAS, in its implementation form: with E = I/(h gamma) - J, stage i solves
E k_i = f(y + sum_j a_ij k_j) + (1/h) sum_j c_ij k_j; the embedded (order 3)
solution is the argument of stage 6 and the error estimate is k_6. The
model is autonomous within a frame (the input is held), so no df/dt terms.
``tests/test_rodas_tableau.py`` checks the order conditions of these numbers.

The whole frame runs compiled: the right-hand side, its analytic Jacobian
(:mod:`emulator.model.derivatives`; the colored finite differences of
:mod:`emulator.solver.jacobian` on request), the LU and the stages, with no
Python on the way.
"""

from __future__ import annotations

import math

from emulator.kernel import kernel
from emulator.model.air_supply import supply_frame
from emulator.model.coefficients import KC, KC_STRIDE, KV, VEHICLE0, K
from emulator.model.derivatives import jacobian
from emulator.model.drive import drive_frame
from emulator.model.rhs import rhs
from emulator.model.states import S
from emulator.model.wheels import settle, vehicle_idle
from emulator.solver import lu_unrolled, sparse_lu
from emulator.solver.frame_state import (
    W_DELTA,
    W_DY,
    W_F0,
    W_FW,
    W_K1,
    W_K2,
    W_K3,
    W_K4,
    W_K5,
    W_K6,
    W_PERM,
    W_YNEW,
    W_YT,
    W_YW,
)
from emulator.solver.jacobian import fd_jacobian
from emulator.solver.linalg import lu_factor, lu_solve
from emulator.solver.packed import first, part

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
#: A step refused for crossing a rod region boundary is retried this much shorter (at least h_event).
FAC_MIN_EVENT = 0.1
#: A step that would land within this fraction of the frame end is stretched to land on it.
LANDING_SLACK = 1e-9

ROD_X0 = int(S.x1)
IDLE_SLOT = VEHICLE0 + int(KV.IDLE)

# Status codes of advance()
OK = 0
STEP_TOO_SMALL = 1
TOO_MANY_STEPS = 2


#: A rod this close below 0 [m] counts as free for the crossings (far below the strokes' 1e-8 m
#: tolerance): a rod that rests on the back cover's edge, in a chamber vented to exactly atmospheric
#: (a modulator's exhaust open), creeps to x = 0 through ever smaller values, and each sign change
#: would count as a crossing resolved with short steps, until the frame gave up.
REGION_BAND_M = 1e-12


@kernel
def rod_regions(y, c) -> int:
    """The region of each rod (below 0, free, on the cover beyond s) as one number, eq. (30).

    A step whose end lies in other regions than its start crossed a
    discontinuity of the right-hand side (the covers' stiffness and damping
    switch in or out); :func:`advance` resolves such crossings with short steps.
    """
    code = 0
    for j in range(4):
        x = y[ROD_X0 + j]
        region = 0 if x < -REGION_BAND_M else (2 if x > c[K.CHAMBER0 + j * KC_STRIDE + KC.S] else 1)
        code = code * 3 + region
    return code


# Lists of the packed index arrays (emulator.solver.packed) passed to the compiled code:
# ``ji`` the Jacobian's colors and pattern (jacobian.Structure), ``li`` the sparse LU (sparse_lu.Symbolic).
JI_GROUP_PTR, JI_GROUP_COLS, JI_COL_PTR, JI_ROW_IDX = range(4)
LI_PERM, LI_ENTRIES_PTR, LI_ENTRIES, LI_BELOW_PTR, LI_BELOW, LI_RIGHT_PTR, LI_RIGHT = range(7)
LI_LOWER_PTR, LI_LOWER, LI_UPPER_PTR, LI_UPPER, LI_DENSE_PTR, LI_DENSE = range(7, 13)
#: part(li, LI_UNROLLED)[0] == 1: the structure is the model's; lu_unrolled's straight-line code serves it.
LI_UNROLLED = 13

# Factorizations made by _factor (BRAKE: of the brake's states alone, the vehicle idle)
SINGULAR, SPARSE, DENSE, UNROLLED, BRAKE = 0, 1, 2, 3, 4


@kernel
def _factor(jac, fac, li, e_lu, piv, diag0, idle=False) -> int:
    """Factor E = fac I - J, rows and columns in the order part(li, LI_PERM).

    Sparse without row exchanges when no pivot is cancelled (the unrolled
    code of :mod:`.lu_unrolled` for the model's structure, the index loops of
    :mod:`.sparse_lu` for any other); else dense with partial pivoting.
    ``idle``: the vehicle stands idle, so its rows of J are zero but for the
    valves' lags on the diagonal: the vehicle's part of every stage is then an
    exact zero and the brake's part solves the brake block alone (unrolled
    code only). Returns BRAKE, UNROLLED, SPARSE, DENSE or SINGULAR.
    """
    if first(li, LI_UNROLLED) == 1:  # (the permutation is cut below only where it serves)
        if idle and lu_unrolled.load_factor_brake(jac, fac, e_lu):
            return BRAKE
        if not idle and lu_unrolled.load_factor(jac, fac, e_lu):
            return UNROLLED
    else:
        perm = part(li, LI_PERM)
        sparse_lu.load(jac, fac, perm, part(li, LI_ENTRIES_PTR), part(li, LI_ENTRIES), e_lu)
        below_ptr, below = part(li, LI_BELOW_PTR), part(li, LI_BELOW)
        if sparse_lu.factor(e_lu, below_ptr, below, part(li, LI_RIGHT_PTR), part(li, LI_RIGHT), diag0):
            return SPARSE
    sparse_lu.load(jac, fac, part(li, LI_PERM), part(li, LI_DENSE_PTR), part(li, LI_DENSE), e_lu)
    return DENSE if lu_factor(e_lu, piv) else SINGULAR


@kernel(inline="always")
def _solve(e_lu, piv, li, mode, b, tmp) -> None:
    """b <- E^-1 b with the factors of :func:`_factor`."""
    if mode == UNROLLED:
        lu_unrolled.solve(e_lu, b)
        return
    if mode == BRAKE:
        lu_unrolled.solve_brake(e_lu, b)
        return
    perm = part(li, LI_PERM)
    n = b.shape[0]
    for ip in range(n):
        tmp[ip] = b[perm[ip]]
    if mode == SPARSE:
        lower_ptr, lower = part(li, LI_LOWER_PTR), part(li, LI_LOWER)
        sparse_lu.solve(e_lu, lower_ptr, lower, part(li, LI_UPPER_PTR), part(li, LI_UPPER), tmp)
    else:
        lu_solve(e_lu, piv, tmp)
    for ip in range(n):
        b[perm[ip]] = tmp[ip]


@kernel(inline="always")
def _stage(e_lu, piv, li, mode, m, dy, acc, inv_h, kout, tmp) -> None:
    """k = E^-1 (dy + acc / h) over the first ``m`` states; ``acc`` is sum_j c_ij k_j."""
    for i in range(m):
        kout[i] = dy[i] + acc[i] * inv_h
    _solve(e_lu, piv, li, mode, kout, tmp)


@kernel(inline="always")
def step_rows(wv):
    """The rows of the work matrix ``wv`` (:mod:`.frame_state`) a step uses, as views in the order
    :func:`_attempt` takes them. :func:`advance` cuts them once a frame: a view cut at every step
    would take and drop a reference count each time (an atomic operation)."""
    return (
        wv[W_F0],
        wv[W_K1],
        wv[W_K2],
        wv[W_K3],
        wv[W_K4],
        wv[W_K5],
        wv[W_K6],
        wv[W_YT],
        wv[W_DY],
        wv[W_FW],
        wv[W_YNEW],
        wv[W_PERM],
        wv[W_DELTA],
    )


@kernel(inline="always")
def _attempt(r, y, yh, c, h, jac, e_lu, piv, li, atol, rtol, rows) -> float:
    """One RODAS4 step of size ``h`` from ``y``; the result in the W_YNEW row. Returns the error norm.

    ``r``: the frame record (its dense-LU count); ``rows``: :func:`step_rows` of its work matrix."""
    f0, k1, k2, k3, k4, k5, k6, yt, dy, acc, ynew, tmp, delta = rows
    n = y.shape[0]
    mode = _factor(jac, 1.0 / (h * GAMMA), li, e_lu, piv, delta, c[IDLE_SLOT] != 0.0)
    if mode == SINGULAR:
        return math.inf
    if mode == DENSE:
        r.dense_lu += 1
    inv_h = 1.0 / h
    # The states a stage moves: all, or, on the brake block, the brake's alone (the vehicle's stay
    # where they are, as the whole system's exact zeros would leave them).
    m = lu_unrolled.N_BRAKE if mode == BRAKE else n
    for i in range(m, n):
        yt[i] = y[i]
        ynew[i] = y[i]

    for i in range(m):
        k1[i] = f0[i]
    _solve(e_lu, piv, li, mode, k1, tmp)

    for i in range(m):
        yt[i] = y[i] + A21 * k1[i]
        acc[i] = C21 * k1[i]
    rhs(yt, yh, c, dy)
    _stage(e_lu, piv, li, mode, m, dy, acc, inv_h, k2, tmp)

    for i in range(m):
        yt[i] = y[i] + A31 * k1[i] + A32 * k2[i]
        acc[i] = C31 * k1[i] + C32 * k2[i]
    rhs(yt, yh, c, dy)
    _stage(e_lu, piv, li, mode, m, dy, acc, inv_h, k3, tmp)

    for i in range(m):
        yt[i] = y[i] + A41 * k1[i] + A42 * k2[i] + A43 * k3[i]
        acc[i] = C41 * k1[i] + C42 * k2[i] + C43 * k3[i]
    rhs(yt, yh, c, dy)
    _stage(e_lu, piv, li, mode, m, dy, acc, inv_h, k4, tmp)

    for i in range(m):
        yt[i] = y[i] + A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]
        acc[i] = C51 * k1[i] + C52 * k2[i] + C53 * k3[i] + C54 * k4[i]
    rhs(yt, yh, c, dy)
    _stage(e_lu, piv, li, mode, m, dy, acc, inv_h, k5, tmp)

    for i in range(m):
        yt[i] += k5[i]  # the embedded solution of order 3
        acc[i] = C61 * k1[i] + C62 * k2[i] + C63 * k3[i] + C64 * k4[i] + C65 * k5[i]
    rhs(yt, yh, c, dy)
    _stage(e_lu, piv, li, mode, m, dy, acc, inv_h, k6, tmp)

    err = 0.0
    for i in range(m):
        ynew[i] = yt[i] + k6[i]
        sk = atol[i] + rtol * max(abs(y[i]), abs(ynew[i]))
        err += (k6[i] / sk) ** 2
    # RMS over the seed model's state count, not n: states at rest (a standing vehicle, idle
    # valves) add exact zeros, so they leave the norm, and the steps, as they were without them.
    err = math.sqrt(err / r.n_norm)
    if not math.isfinite(err):
        return math.inf
    return err


@kernel
def advance(state, yh, duration, c, ji, li) -> int:
    """Advance the record's ``y`` in place by ``duration`` [s] with the input ``yh`` held.

    ``state``: the frame record of :mod:`.frame_state` (one element): the tolerances
    (rtol, the finite-difference relative step, h_floor, h_min, h_event, fd_jacobian
    for the colored finite-difference Jacobian instead of the analytic one), the
    step-size controller it keeps between frames, and this frame's statistics
    (accepted and rejected steps, right-hand side and Jacobian evaluations). ``ji``,
    ``li``: packed index lists of the Jacobian and of the sparse LU (JI_*, LI_*).
    A step is refused (and retried smaller) if its error norm exceeds 1 or if it
    would make one of the first ``n_pressures`` states (absolute pressures)
    non-positive, or if it moved a rod into another region of eq. (30) in a
    step longer than ``h_event``. A finite step no longer than ``h_floor`` is accepted even
    with an error norm above 1 (counted as ``forced``): a discontinuous
    right-hand side, such as the paper's switching relay exhaust chattering
    in sliding mode, would otherwise shrink the step without end. Returns
    OK, or STEP_TOO_SMALL / TOO_MANY_STEPS with ``y`` at the last accepted point.
    """
    r = state[0]
    # y as a plain contiguous view (r.y[:]), the type of the stages' wv rows: the model's functions
    # are then compiled for one array type, not for the record's nested array as well (twice the
    # compile time of rhs, the largest).
    y, atol, typical, jac, e_lu, piv, wv = r.y[:], r.atol, r.typical, r.jac, r.e_lu, r.piv, r.wv
    rows = step_rows(wv)
    f0, ynew = wv[W_F0], wv[W_YNEW]
    rtol, rel_step, h_floor, h_min, h_event = r.rtol, r.fd_step, r.h_floor, r.h_min, r.h_event
    fd_jac = r.fd_jacobian != 0
    max_steps, n_pressures = r.max_steps, r.n_pressures
    settle(y, c)  # a vehicle creeping down a grade its brakes hold comes to rest ([V-10])
    drive_frame(y, c, duration)  # the clutch, the gear and the engine's command for the frame
    supply_frame(y, c, duration)  # the governor, the protection valve, the supply's flows for the frame
    regions = rod_regions(y, c)
    c[IDLE_SLOT] = vehicle_idle(y, c)  # the vehicle's rows are skipped over a frame it stands idle
    group_ptr, group_cols = part(ji, JI_GROUP_PTR), part(ji, JI_GROUP_COLS)
    col_ptr, row_idx = part(ji, JI_COL_PTR), part(ji, JI_ROW_IDX)
    r.accepted = 0
    r.rejected = 0
    r.rhs_evals = 0
    r.jac_evals = 0
    r.forced = 0
    r.dense_lu = 0
    r.events = 0
    t = 0.0
    h = min(r.h, duration)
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
            r.rhs_evals += 1
            if fd_jac:
                fd_jacobian(
                    y,
                    yh,
                    c,
                    f0,
                    group_ptr,
                    group_cols,
                    col_ptr,
                    row_idx,
                    typical,
                    rel_step,
                    jac,
                    wv[W_YW],
                    wv[W_FW],
                    wv[W_DELTA],
                )
                r.rhs_evals += group_ptr.shape[0] - 1
            else:
                jacobian(y, yh, c, typical, rel_step, jac)
            r.jac_evals += 1
            need_jac = False
        err = _attempt(r, y, yh, c, h_step, jac, e_lu, piv, li, atol, rtol, rows)
        r.rhs_evals += 5
        for i in range(n_pressures):
            if ynew[i] <= 0.0:
                err = math.inf
        fac = min(FAC_MAX, max(FAC_MIN, (err**ORDER_EXP) / SAFE)) if err < math.inf else FAC_MAX
        h_new = h_step / fac
        if err <= 1.0 and h_step > h_event and rod_regions(ynew, c) != regions:
            err = 2.0  # crossed a rod region boundary in a long step: retry shorter
            h_new = max(h_event, h_step * FAC_MIN_EVENT)
            r.events += 1
        forced = err > 1.0 and err < math.inf and h_step <= h_floor
        if forced:
            r.forced += 1
            h_new = h_floor
        if err <= 1.0 or forced:
            if r.n_acc >= 1.0:  # Gustafsson's predictive controller
                fac_g = (r.h_acc / h_step) * (err * err / r.err_acc) ** ORDER_EXP / SAFE
                fac_g = min(FAC_MAX, max(FAC_MIN, fac_g))
                h_new = h_step / max(fac, fac_g)
            r.h_acc = h_step
            r.err_acc = max(ERR_ACC_FLOOR, err)
            r.n_acc += 1.0
            for i in range(y.shape[0]):
                y[i] = ynew[i]
            regions = rod_regions(y, c)
            t = duration if landing else t + h_step
            if rejected_last:
                h_new = min(h_new, h_step)
            if landing:
                h_new = max(h_new, h)  # a step shortened to land is no reason to shrink
            h = min(h_new, duration)
            rejected_last = False
            need_jac = True
            r.accepted += 1
        else:
            h = h_new
            rejected_last = True
            r.rejected += 1
    settle(y, c)  # and at its end: the frame's rows show a stopped vehicle at rest, not its overshoot
    r.h = h
    return OK


@kernel
def advance_frames(
    state, yh_frames, duration, c, ji, li, y_out, steps_out, inputs, inputs_at, stop_index, stop_at
) -> tuple[int, int]:
    """:func:`advance` for each input of ``yh_frames`` in turn, without returning to Python between.

    Frame k's end state goes to ``y_out[k]``, its accepted and rejected steps to
    ``steps_out[k]``. Returns (status, frames run): OK, or the status of the frame that
    failed; the frames before it are complete (the record's ``n_acc`` and the outputs say how far).
    ``inputs``: when it has a row per frame, row k is written into ``c[inputs_at:]`` before
    frame k (the modulators' commands, modes and setpoints); with no rows, ``c`` stays.
    ``stop_index`` >= 0: the run ends after the first frame whose end state has
    ``y[stop_index] <= stop_at`` (the vehicle at rest), not at the end of ``yh_frames``.
    """
    r = state[0]
    y = r.y
    per_frame = inputs.shape[0] > 0
    for k in range(yh_frames.shape[0]):
        if per_frame:
            for i in range(inputs.shape[1]):
                c[inputs_at + i] = inputs[k, i]
        status = advance(state, yh_frames[k], duration, c, ji, li)
        steps_out[k, 0] = r.accepted
        steps_out[k, 1] = r.rejected
        if status != OK:
            steps_out[k, 2] = 1
            return status, k
        for i in range(y.shape[0]):
            y_out[k, i] = y[i]
        if stop_index >= 0 and y[stop_index] <= stop_at:
            return OK, k + 1
    return OK, yh_frames.shape[0]
