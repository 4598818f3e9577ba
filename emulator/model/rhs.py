"""The right-hand side dy/dt of the 61-state model: eqs. (1)-(30) (docs/model.md, Pressures), the
modulators (M1)-(M4), the wheels and vehicle (V1)-(V8) and the vehicle in the plane (P1)-(P8).

``y``: state vector (:class:`emulator.model.states.S`); ``yh``: plunger travel
[m], held constant by the caller over a frame; ``c``: coefficient vector
(:mod:`emulator.model.coefficients`). Flows q(a->b) = psi g(p_a, p_b) are in
[Pa m^3/s]: dp/dt = q / V.

Beyond the paper, for fault injection only: a leak orifice from any pressure
state to atmosphere (psi in the coefficient vector, 0 when healthy, same flow
law (45)), and valve pistons held in place (stuck valves). Healthy
coefficients leave eqs. (1)-(46) exactly as they are.

Each chamber's air passes its modulator (eq. (M4)): the backup valve B scales
the last pipe's flow by its opening (1 de-energised: the seed's pipe, bit for
bit), the inlet I feeds it from the circuit's reservoir (Z2 front, Z3 rear),
the exhaust E vents it. De-energised and standing, every added term is an
exact zero.
"""

from __future__ import annotations

import numpy as np

from emulator.kernel import kernel
from emulator.model import brake_valve, chambers, relay_valve
from emulator.model.air_supply import supply_rates
from emulator.model.coefficients import KV, LEAK0, VEHICLE0, VOLUME0, K
from emulator.model.drive import drive_rates
from emulator.model.flow import g
from emulator.model.modulator import VALVE_B, VALVE_E, VALVE_I, opening, valve_rates
from emulator.model.states import CHAMBERS, N_PRESSURES, S
from emulator.model.wheels import vehicle_rates, zero_vehicle_rows

#: State index of chamber S1..S4's pressure (a global array: a constant to numba).
CHAMBER_INDEX = np.array([int(k) for k in CHAMBERS], dtype=np.int64)
#: The reservoir each modulator's inlet I draws from: Z2 (front circuit), Z3 (rear, the relay's supply).
INLET_SUPPLY = np.array([S.pz2, S.pz2, S.pz3, S.pz3], dtype=np.int64)


@kernel(inline="always")
def modulator_flows(y, c, j: int, q_pipe: float) -> tuple[float, float, float]:
    """Flows of wheel ``j``'s modulator [Pa m^3/s], eq. (M4): through B (``q_pipe``, the last
    pipe's flow, scaled by B's opening), in through I from the reservoir, out through E."""
    if c[VEHICLE0 + KV.IDLE] != 0.0:  # B open, I and E closed: the seed's pipe
        return q_pipe, 0.0, 0.0
    pk, pa, sh = y[CHAMBER_INDEX[j]], c[K.PA], c[K.SHAPE]
    s_b, _, _ = opening(y, c, j, VALVE_B, pk - pa)
    s_i, _, _ = opening(y, c, j, VALVE_I, pk - pa)
    s_e, _, _ = opening(y, c, j, VALVE_E, pk - pa)
    q_b = s_b * q_pipe
    q_i = s_i * (c[VEHICLE0 + KV.PSI_I] * g(y[INLET_SUPPLY[j]], pk, sh)) if s_i != 0.0 else 0.0
    q_e = s_e * (c[VEHICLE0 + KV.PSI_E] * g(pk, pa, sh)) if s_e != 0.0 else 0.0
    return q_b, q_i, q_e


@kernel
def valve_flows(y, yh: float, c) -> tuple[float, float, float, float, float, float]:
    """Flows through the variable channels [Pa m^3/s]: (q_d1, q_o1, q_d2, q_o2, q_di, q_oi).

    Brake valve inlets d1 (11->12), d2 (21->22) and exhausts o1 (12->a),
    o2 (22->a), eqs. (31)-(44); relay inlet di (1->2) and exhaust oi (2->a),
    eq. (46).
    """
    sh, pa = c[K.SHAPE], c[K.PA]
    p11, p12, p13, p21, p22 = y[S.p11], y[S.p12], y[S.p13], y[S.p21], y[S.p22]
    y1, y2 = brake_valve.displacements(yh, p11, p12, p13, p21, p22, c)
    fo1, fd1, fo2, fd2 = brake_valve.openings(y1, y2, c)
    q_d1 = c[K.PSI_D1] * fd1 * g(p11, p12, sh)
    q_o1 = c[K.PSI_O1] * fo1 * g(p12, pa, sh)
    q_d2 = c[K.PSI_D2] * fd2 * g(p21, p22, sh)
    q_o2 = c[K.PSI_O2] * fo2 * g(p22, pa, sh)
    p1, p2, p4 = y[S.p1], y[S.p2], y[S.p4]
    yr = relay_valve.displacement(p4, p2, c)
    f_in, f_out = relay_valve.openings(yr, p4, p2, c)
    q_di = c[K.PSI_R] * f_in * g(p1, p2, sh)
    q_oi = c[K.PSI_R] * f_out * g(p2, pa, sh)
    return q_d1, q_o1, q_d2, q_o2, q_di, q_oi


@kernel(inline="always")
def long_pipe(
    y, out, q_in: float, l1: int, l2: int, l3: int, downstream: int, psi: float, volume: float, sh: float
) -> float:
    """A long pipe's three chambers ``l1``, ``l2``, ``l3`` fed by ``q_in`` [Pa m^3/s]: their dp/dt into
    ``out``, eqs. (3)-(8), (14)-(16), (20)-(22); returns the flow out to ``downstream``."""
    q_a = psi * g(y[l1], y[l2], sh)
    q_b = psi * g(y[l2], y[l3], sh)
    q_out = psi * g(y[l3], y[downstream], sh)
    out[l1] = (q_in - q_a) / volume
    out[l2] = (q_a - q_b) / volume
    out[l3] = (q_b - q_out) / volume
    return q_out


@kernel
def rhs(y, yh: float, c, out) -> None:
    """Write dy/dt into ``out``: eqs. (1)-(28) for the pressures, (29)-(30) for the rods, (M2) for
    the valve openings, (V1)-(V8) for the wheels and the vehicle."""
    sh = c[K.SHAPE]
    q_d1, q_o1, q_d2, q_o2, q_di, q_oi = valve_flows(y, yh, c)

    # Containers (1), (2), (26)
    q_z1 = c[K.PSI5] * g(y[S.pz1], y[S.pl11], sh)
    q_z2 = c[K.PSI6] * g(y[S.pz2], y[S.pl21], sh)
    q_z3 = c[K.PSI18] * g(y[S.pz3], y[S.p1], sh)
    out[S.pz1] = -q_z1 / c[K.VZ1]  # Z2 and Z3 below, with the inlets they feed

    # The long pipes, each three chambers between four equal throttles
    q_5 = long_pipe(y, out, q_z1, S.pl11, S.pl12, S.pl13, S.p11, c[K.PSI5], c[K.VL5], sh)  # (3)-(5)
    q_6 = long_pipe(y, out, q_z2, S.pl21, S.pl22, S.pl23, S.p21, c[K.PSI6], c[K.VL6], sh)  # (6)-(8)
    q_8in = c[K.PSI8] * g(y[S.p12], y[S.pl41], sh)
    q_8 = long_pipe(y, out, q_8in, S.pl41, S.pl42, S.pl43, S.p4, c[K.PSI8], c[K.VL8], sh)  # (20)-(22)
    q_9in = c[K.PSI9] * g(y[S.p22], y[S.pl31], sh)
    q_9 = long_pipe(y, out, q_9in, S.pl31, S.pl32, S.pl33, S.pw, c[K.PSI9], c[K.VL9], sh)  # (14)-(16)

    # Brake valve (9)-(13)
    q_13 = c[K.PSI13] * g(y[S.p12], y[S.p13], sh)
    out[S.p11] = (q_5 - q_d1) / c[K.V11]
    out[S.p12] = (q_d1 - q_o1 - q_13 - q_8in) / c[K.V12]
    out[S.p13] = q_13 / c[K.V13]
    out[S.p21] = (q_6 - q_d2) / c[K.V21]
    out[S.p22] = (q_d2 - q_o2 - q_9in) / c[K.V22]

    # Tee (17) and front chambers S1, S2 (18), (19) through pipes 10, 14 and their modulators (M4)
    q_k1, q_i1, q_e1 = modulator_flows(y, c, 0, c[K.PSI10] * g(y[S.pw], y[S.pk1], sh))
    q_k2, q_i2, q_e2 = modulator_flows(y, c, 1, c[K.PSI14] * g(y[S.pw], y[S.pk2], sh))
    out[S.pw] = (q_9 - q_k1 - q_k2) / c[K.VW]

    # Relay valve (23)-(25) and rear chambers S3, S4 (27), (28) through pipes 20, 21
    q_k3, q_i3, q_e3 = modulator_flows(y, c, 2, c[K.PSI20] * g(y[S.p2], y[S.pk3], sh))
    q_k4, q_i4, q_e4 = modulator_flows(y, c, 3, c[K.PSI21] * g(y[S.p2], y[S.pk4], sh))
    out[S.p4] = q_8 / c[K.VR4]
    out[S.p1] = (q_z3 - q_di) / c[K.VR1]
    out[S.p2] = (q_di - q_oi - q_k3 - q_k4) / c[K.VR2]

    # Reservoirs Z2, Z3 feed the inlets (M4)
    out[S.pz2] = -(q_z2 + q_i1 + q_i2) / c[K.VZ2]
    out[S.pz3] = -(q_z3 + q_i3 + q_i4) / c[K.VZ3]

    # Chambers and rods (29), (30)
    pa = c[K.PA]
    inflow = (q_k1 + q_i1 - q_e1, q_k2 + q_i2 - q_e2, q_k3 + q_i3 - q_e3, q_k4 + q_i4 - q_e4)
    for j in range(4):
        k = CHAMBER_INDEX[j]
        pk, x, v = y[k], y[S.x1 + j], y[S.v1 + j]
        leak = c[LEAK0 + k] * g(pk, pa, sh) if c[LEAK0 + k] != 0.0 else 0.0
        out[k] = chambers.pressure_rate(inflow[j] - leak, pk, x, v, c, j)
        out[S.x1 + j] = v
        out[S.v1 + j] = chambers.rod_acceleration(pk, x, v, pa, c, j)

    # Fault: leak orifices to atmosphere (psi 0 when healthy); chambers above, at their volume
    for i in range(N_PRESSURES):
        if c[LEAK0 + i] != 0.0 and c[VOLUME0 + i] != 0.0:
            out[i] -= c[LEAK0 + i] * g(y[i], pa, sh) / c[VOLUME0 + i]

    if c[VEHICLE0 + KV.IDLE] != 0.0:
        zero_vehicle_rows(out, None)
    else:
        valve_rates(y, c, out)
        vehicle_rates(y, c, out)
    drive_rates(y, c, out)
    supply_rates(y, c, out)
