"""The 72 states of docs/model.md, States, their order, units and initial values.

The seed's 36 (pressures, rod strokes and speeds) first, then the vehicle's 19:
four wheel speeds, the vehicle's speed, distance and lagged deceleration, and
the openings of the twelve solenoid valves (B, I, E at each wheel); then the
road plane's 6: lateral velocity, yaw rate, heading, position X and Y, and the
lagged lateral acceleration.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class S(IntEnum):
    """State indices. Pressures are absolute [Pa], x [m], v [m/s]; wheel speeds w [rad/s], vehicle
    speed vx [m/s], distance dist [m], lagged deceleration af [m/s^2], valve openings s [1]; lateral
    velocity vy [m/s], yaw rate r [rad/s], heading psi [rad], position X, Y [m], lagged lateral
    acceleration ayf [m/s^2]."""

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
    w1 = 36  # wheel speeds: front left, front right, rear left, rear right (at S1..S4)
    w2 = 37
    w3 = 38
    w4 = 39
    vx = 40  # vehicle speed
    dist = 41  # distance travelled
    af = 42  # deceleration, lagged (load transfer)
    sb1 = 43  # backup valve B openings (de-energised: open, 1)
    sb2 = 44
    sb3 = 45
    sb4 = 46
    si1 = 47  # inlet valve I openings (de-energised: closed, 0)
    si2 = 48
    si3 = 49
    si4 = 50
    se1 = 51  # exhaust valve E openings (de-energised: closed, 0)
    se2 = 52
    se3 = 53
    se4 = 54
    vy = 55  # lateral velocity, body frame, positive to the left [m/s]
    r = 56  # yaw rate, positive to the left (counter-clockwise from above) [rad/s]
    psi = 57  # heading [rad]
    X = 58  # position of the centre of gravity on the road [m], X along the start's heading
    Y = 59  # ... and Y to its left
    ayf = 60  # lateral acceleration, lagged (lateral load transfer) [m/s^2]
    te = 61  # the engine's actual torque [N m]
    gear = 62  # the gear engaged, 1-12 (0: the engine is off); held over a frame
    clutch = 63  # the clutch: 0 open, 1 slipping (launch), 2 closed; held over a frame
    shift = 64  # time left of a shift's torque interruption [s]; held over a frame
    ne_free = 65  # the engine speed while the clutch is open or slips [rad/s]; held over a frame
    s = 66  # signed travel, integral of v_x [m]: a roll-back takes it back (dist counts it forward)
    p_sup = 67  # the supply line between the compressor and the protection valve [Pa abs]; held over a frame
    governor = 68  # the governor: 1 the compressor delivers, 0 it idles; held over a frame
    cv1 = 69  # the protection valve's circuit to Z1: 1 open, 0 closed; held over a frame
    cv2 = 70  # ... to Z2
    cv3 = 71  # ... to Z3


N_STATES = len(S)
#: The seed model's states (docs/model.md, States): pressures, rod strokes and speeds.
N_BRAKE_STATES = 36
N_PRESSURES = 28
PRESSURES: tuple[S, ...] = tuple(S)[:N_PRESSURES]
STROKES: tuple[S, ...] = (S.x1, S.x2, S.x3, S.x4)
VELOCITIES: tuple[S, ...] = (S.v1, S.v2, S.v3, S.v4)
CHAMBERS: tuple[S, ...] = (S.pk1, S.pk2, S.pk3, S.pk4)
WHEELS: tuple[S, ...] = (S.w1, S.w2, S.w3, S.w4)
BACKUP: tuple[S, ...] = (S.sb1, S.sb2, S.sb3, S.sb4)
INLET: tuple[S, ...] = (S.si1, S.si2, S.si3, S.si4)
EXHAUST: tuple[S, ...] = (S.se1, S.se2, S.se3, S.se4)
VALVES: tuple[S, ...] = BACKUP + INLET + EXHAUST
#: The road plane's states; :data:`PLACE` of them are quadratures (where the truck is, not how it
#: moves): nothing depends on them but themselves.
PLANAR: tuple[S, ...] = (S.vy, S.r, S.psi, S.X, S.Y, S.ayf)
PLACE: tuple[S, ...] = (S.psi, S.X, S.Y)
#: The drive's states: the engine's torque, then those held over a frame (no rate, no Jacobian);
#: with the signed travel, the states the LU orders last.
DRIVE: tuple[S, ...] = (S.te, S.gear, S.clutch, S.shift, S.ne_free)
HELD: tuple[S, ...] = (S.gear, S.clutch, S.shift, S.ne_free, *(S.p_sup, S.governor, S.cv1, S.cv2, S.cv3))
#: The air supply's states (docs/model.md, The air supply).
SUPPLY: tuple[S, ...] = (S.p_sup, S.governor, S.cv1, S.cv2, S.cv3)
ORDERED_LAST: tuple[S, ...] = (*DRIVE, S.s, *SUPPLY)
#: The wheel names, in the order of the chambers and wheel states.
WHEEL_NAMES = ("fl", "fr", "rl", "rr")

#: The circuits a reservoir feeds at rest: what is at supply pressure initially.
RESERVOIR_CIRCUITS: dict[str, tuple[S, ...]] = {
    "Z1": (S.pz1, S.pl11, S.pl12, S.pl13, S.p11),
    "Z2": (S.pz2, S.pl21, S.pl22, S.pl23, S.p21),
    "Z3": (S.pz3, S.p1),
}


def initial_state(
    p_supply_abs: float,
    p_atm: float,
    drained: tuple[str, ...] = (),
    *,
    v0_mps: float = 0.0,
    wheel_radius_m: float = 1.0,
) -> np.ndarray:
    """Initial state of docs/model.md, States.

    Reservoirs Z1-Z3 with the chambers they feed at rest (pipes 5 and 6, p11,
    p21, p1) at the supply pressure ``p_supply_abs`` [Pa abs]; everything else
    at ``p_atm`` [Pa]; x = v = 0. A reservoir named in ``drained`` ("Z1",
    "Z2", "Z3") starts empty (at ``p_atm``), with the chambers it feeds.
    The vehicle at ``v0_mps`` [m/s] with every wheel rolling (w = v0 / r, r =
    ``wheel_radius_m``), distance and deceleration 0; every solenoid
    de-energised: B open (1), I and E closed (0).
    """
    unknown = sorted(set(drained) - set(RESERVOIR_CIRCUITS))
    if unknown:
        raise ValueError(f"unknown reservoir(s) {', '.join(unknown)}; expected Z1, Z2 or Z3")
    y = np.zeros(N_STATES)
    y[:N_PRESSURES] = p_atm
    for name, members in RESERVOIR_CIRCUITS.items():
        if name not in drained:
            y[list(members)] = p_supply_abs
    y[S.vx] = v0_mps
    y[list(WHEELS)] = v0_mps / wheel_radius_m
    y[S.p_sup] = p_supply_abs  # behind the protection valve, at the reservoirs' pressure
    y[list(BACKUP)] = 1.0
    return y
