"""The Jacobian's sparsity, known from the model's structure, and its colored finite differences.

Each derivative depends on a few states only (its neighbours along the pipe
chains; the valve algebra couples the five brake-valve chambers). Columns
that share no row are perturbed together, so the whole Jacobian costs one
right-hand-side evaluation per color instead of one per state.
"""

from __future__ import annotations

import numpy as np

from emulator.kernel import kernel
from emulator.model.derivatives import difference_step
from emulator.model.rhs import rhs
from emulator.model.states import (
    BACKUP,
    CHAMBERS,
    EXHAUST,
    INLET,
    N_STATES,
    ORDERED_LAST,
    STROKES,
    VELOCITIES,
    WHEELS,
    S,
)
from emulator.model.states import N_BRAKE_STATES as N_BRAKE
from emulator.solver import sparse_lu

#: The five chambers whose pressures set the brake-valve pistons (41)-(44).
_VALVE = (S.p11, S.p12, S.p13, S.p21, S.p22)
#: The relay piston follows p4 - p2 (46).
_RELAY = (S.p4, S.p2)
#: The vehicle's motion in the plane and its load transfers' lags: every tyre force depends on all.
_MOTION = (S.vx, S.vy, S.r, S.af, S.ayf)


def _chain(*states: S) -> dict[S, set[S]]:
    """A chain of chambers joined by throttles: each depends on itself and its neighbours."""
    deps: dict[S, set[S]] = {}
    for i, s in enumerate(states):
        deps[s] = {s, *states[max(i - 1, 0) : i + 2]}
    return deps


def dependencies() -> dict[S, set[S]]:
    """For each state, the states its derivative depends on (docs/model.md, Pressures)."""
    deps: dict[S, set[S]] = {s: {s} for s in S}

    def add(target: S, *sources: S) -> None:
        deps[target] |= set(sources)

    for chain in (
        (S.pz1, S.pl11, S.pl12, S.pl13, S.p11),  # pipe 5
        (S.pz2, S.pl21, S.pl22, S.pl23, S.p21),  # pipe 6
        (S.p22, S.pl31, S.pl32, S.pl33, S.pw),  # pipe 9
        (S.p12, S.pl41, S.pl42, S.pl43, S.p4),  # pipe 8
        (S.pz3, S.p1),  # pipe 18
        (S.p12, S.p13),  # throttle d13
        (S.pw, S.pk1),  # pipe 10
        (S.pw, S.pk2),  # pipe 14
        (S.p2, S.pk3),  # pipe 20
        (S.p2, S.pk4),  # pipe 21
    ):
        for s, d in _chain(*chain).items():
            add(s, *d)
    for s in (S.p11, S.p12, S.p21, S.p22):  # valve flows d1, o1, d2, o2
        add(s, *_VALVE)
    for s in (S.p1, S.p2):  # relay flows di (1 -> 2), oi (2 -> a)
        add(s, S.p1, S.p2, *_RELAY)
    for k, x, v in zip(CHAMBERS, STROKES, VELOCITIES, strict=True):
        add(k, x, v)  # (18): volume and volume rate
        add(x, v)  # (29)
        add(v, k, x)  # (30)
    reservoirs = (S.pz2, S.pz2, S.pz3, S.pz3)  # what each modulator's inlet draws from
    upstream = (S.pw, S.pw, S.p2, S.p2)  # where each backup valve's pipe comes from
    for k, w, b, i, e, z, up in zip(
        CHAMBERS, WHEELS, BACKUP, INLET, EXHAUST, reservoirs, upstream, strict=True
    ):
        add(k, b, i, e, z)  # (M4): the modulator's flows
        add(z, k, i)  # the inlet draws on its reservoir
        add(up, b)  # the backup valve scales the pipe's flow
        for valve in (b, i, e):
            add(valve, k)  # (M2), (M3): the lag, and the pressure-demand mode's band
        add(w, k, *_MOTION)  # (V1), (P1)-(P5): brake torque, slips, loads
        for s in _MOTION:
            add(s, w)  # (V6), (P6): the tyre forces, the yaw moment, the accelerations' lags
    for s in _MOTION:
        add(s, *_MOTION)
    # (D4), (D5): the drive's torque at the rear wheels, and the differential coupling them
    add(S.te, S.te)
    add(S.w3, S.te, S.w4, S.pk4)
    add(S.w4, S.te, S.w3, S.pk3)
    add(S.dist, S.vx, S.vy)
    add(S.s, S.vx)
    add(S.psi, S.r)
    add(S.X, S.vx, S.vy, S.psi)
    add(S.Y, S.vx, S.vy, S.psi)
    return deps


def pattern() -> np.ndarray:
    """Boolean sparsity pattern P[i, j]: d f_i / d y_j may be nonzero."""
    p = np.zeros((N_STATES, N_STATES), dtype=bool)
    for row, cols in dependencies().items():
        for col in cols:
            p[row, col] = True
    return p


def color_columns(p: np.ndarray) -> np.ndarray:
    """Greedy coloring: columns of one color share no nonzero row. Returns color per column."""
    n = p.shape[1]
    colors = np.full(n, -1, dtype=np.int64)
    rows_of_color: list[np.ndarray] = []
    for j in range(n):
        rows = p[:, j]
        for k, used in enumerate(rows_of_color):
            if not np.any(used & rows):
                colors[j] = k
                used |= rows
                break
        else:
            colors[j] = len(rows_of_color)
            rows_of_color.append(rows.copy())
    return colors


class Structure:
    """Arrays the compiled solver walks: CSC pattern and color groups of the Jacobian, and the
    symbolic LU of the Newton matrix."""

    def __init__(self) -> None:
        p = pattern()
        self.pattern = p
        self.lu = sparse_lu.symbolic(p, last=len(ORDERED_LAST), first=(int(S.s),))
        #: The brake's states alone: the system of a frame the vehicle stands idle (its rows zero).
        self.brake_lu = sparse_lu.symbolic(p[:N_BRAKE, :N_BRAKE])
        colors = color_columns(p)
        self.n_colors = int(colors.max()) + 1
        order = np.argsort(colors, kind="stable")
        self.group_cols = order.astype(np.int64)
        self.group_ptr = np.searchsorted(colors[order], np.arange(self.n_colors + 1)).astype(np.int64)
        cols_rows = [np.flatnonzero(p[:, j]) for j in range(p.shape[1])]
        self.col_ptr = np.cumsum([0] + [len(r) for r in cols_rows]).astype(np.int64)
        self.row_idx = np.concatenate(cols_rows).astype(np.int64)


@kernel
def fd_jacobian(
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
    y_work,
    f_work,
    delta,
) -> None:
    """Forward-difference Jacobian of :func:`emulator.model.rhs.rhs` at ``y`` into ``jac``.

    Only the pattern's entries are written: the others stay as allocated (zero).
    ``f0`` = rhs(y); one rhs evaluation per color group. The step of column j
    is :func:`emulator.model.derivatives.difference_step`.
    """
    n_groups = group_ptr.shape[0] - 1
    for grp in range(n_groups):
        for i in range(y.shape[0]):
            y_work[i] = y[i]
        for q in range(group_ptr[grp], group_ptr[grp + 1]):
            j = group_cols[q]
            delta[j] = difference_step(y, j, typical, rel_step)
            y_work[j] = y[j] + delta[j]
        rhs(y_work, yh, c, f_work)
        for q in range(group_ptr[grp], group_ptr[grp + 1]):
            j = group_cols[q]
            inv = 1.0 / delta[j]
            for r in range(col_ptr[j], col_ptr[j + 1]):
                i = row_idx[r]
                jac[i, j] = (f_work[i] - f0[i]) * inv
