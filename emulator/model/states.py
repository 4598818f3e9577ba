"""The 36 states of docs/model.md, States, their order, units and initial values."""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class S(IntEnum):
    """State indices. Pressures are absolute [Pa], x [m], v [m/s]."""

    pz1 = 0
    pz2 = 1
    pl11 = 2  # pipe 5
    pl12 = 3
    pl13 = 4
    pl21 = 5  # pipe 6
    pl22 = 6
    pl23 = 7
    p11 = 8  # brake valve
    p12 = 9
    p13 = 10
    p21 = 11
    p22 = 12
    pl31 = 13  # pipe 9
    pl32 = 14
    pl33 = 15
    pw = 16  # tee
    pk1 = 17  # S1 front left
    pk2 = 18  # S2 front right
    pl41 = 19  # pipe 8
    pl42 = 20
    pl43 = 21
    p4 = 22  # relay: control
    p1 = 23  # relay: supply
    p2 = 24  # relay: output
    pz3 = 25
    pk3 = 26  # S3 rear left
    pk4 = 27  # S4 rear right
    x1 = 28
    x2 = 29
    x3 = 30
    x4 = 31
    v1 = 32
    v2 = 33
    v3 = 34
    v4 = 35


N_STATES = len(S)
N_PRESSURES = 28
PRESSURES: tuple[S, ...] = tuple(S)[:N_PRESSURES]
STROKES: tuple[S, ...] = (S.x1, S.x2, S.x3, S.x4)
VELOCITIES: tuple[S, ...] = (S.v1, S.v2, S.v3, S.v4)
CHAMBERS: tuple[S, ...] = (S.pk1, S.pk2, S.pk3, S.pk4)

#: The circuits a reservoir feeds at rest: what is at supply pressure initially.
RESERVOIR_CIRCUITS: dict[str, tuple[S, ...]] = {
    "Z1": (S.pz1, S.pl11, S.pl12, S.pl13, S.p11),
    "Z2": (S.pz2, S.pl21, S.pl22, S.pl23, S.p21),
    "Z3": (S.pz3, S.p1),
}


def initial_state(p_supply_abs: float, p_atm: float, drained: tuple[str, ...] = ()) -> np.ndarray:
    """Initial state of docs/model.md, States.

    Reservoirs Z1-Z3 with the chambers they feed at rest (pipes 5 and 6, p11,
    p21, p1) at the supply pressure ``p_supply_abs`` [Pa abs]; everything else
    at ``p_atm`` [Pa]; x = v = 0. A reservoir named in ``drained`` ("Z1",
    "Z2", "Z3") starts empty (at ``p_atm``), with the chambers it feeds.
    """
    unknown = sorted(set(drained) - set(RESERVOIR_CIRCUITS))
    if unknown:
        raise ValueError(f"unknown reservoir(s) {', '.join(unknown)}; expected Z1, Z2 or Z3")
    y = np.zeros(N_STATES)
    y[:N_PRESSURES] = p_atm
    for name, members in RESERVOIR_CIRCUITS.items():
        if name not in drained:
            y[list(members)] = p_supply_abs
    return y
