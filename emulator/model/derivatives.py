"""The analytic Jacobian d(rhs)/dy of the 61-state model: (1)-(46), (M1)-(M4), (V1)-(V8), (P1)-(P8).

The right-hand side of :mod:`emulator.model.rhs` differentiated.

Every flow of :func:`emulator.model.rhs.rhs` is q = psi f g(p_a, p_b) with
the open fraction f = 1 for throttles; its partials are psi f dg/dp_a and
psi f dg/dp_b (:func:`emulator.model.flow.dg`), plus psi g df/dp for the
valve channels, whose openings follow the piecewise-linear valve algebra
:func:`emulator.model.brake_valve.displacement_gradients`). On a kink of
the brake valve's algebra or of the covers (30) the one-sided derivative of
the branch the right-hand side takes is used: the brake valve laps on a band
of pressures (the clips of (36), (40)), inside which a held application rests.

The relay valve laps at one point, p4 = p2, and a held application rests on
it. There a one-sided derivative made the Rosenbrock steps chatter across the
lap, each overshoot filled from p1 and vented: p1 lost 28 Pa in a second of
held braking, where the solution holds it. The relay's openings therefore
enter as secants over the finite-difference steps of p4 and p2
(:func:`emulator.model.relay_valve.opening_secants`), which straddle the lap
when the valve sits on it, as the colored finite differences do;
``tests/test_integrator.py`` holds an application and checks p1.

:func:`jacobian` writes every entry of the model's sparsity pattern
(:func:`emulator.solver.jacobian.pattern`), zeros included, and nothing
else; ``tests/test_derivatives.py`` checks both, and every entry against
central differences of the right-hand side, healthy and with each fault slot.
"""

from __future__ import annotations

import numpy as np

from emulator.kernel import kernel
from emulator.model import brake_valve, relay_valve
from emulator.model.air_supply import supply_jacobian
from emulator.model.coefficients import (
    KC,
    KC_STRIDE,
    KV,
    LEAK0,
    VEHICLE0,
    VOLUME0,
    K,
)
from emulator.model.drive import drive_jacobian
from emulator.model.flow import dg, g
from emulator.model.modulator import VALVE_B, VALVE_E, VALVE_I, opening, valve_jacobian
from emulator.model.rhs import CHAMBER_INDEX, INLET_SUPPLY
from emulator.model.states import N_PRESSURES, S
from emulator.model.wheels import vehicle_jacobian, zero_vehicle_rows

#: The brake-valve pressures of the gradients' 5-tuples, in their order (a global array: a constant to numba).
VALVE_PRESSURES = np.array([S.p11, S.p12, S.p13, S.p21, S.p22], dtype=np.int64)
#: Where each chamber S1..S4 takes its air from: the tee, or the relay output.
CHAMBER_SUPPLY = np.array([S.pw, S.pw, S.p2, S.p2], dtype=np.int64)


@kernel
def _throttle(y, a: int, b: int, psi: float, shape: float) -> tuple[float, float]:
    """Partials of q = psi g(y[a], y[b]) with respect to y[a] and y[b] [m^3/s]."""
    da, db = dg(y[a], y[b], shape)
    return psi * da, psi * db


@kernel
def _pipe(y, c, jac, up: int, l1: int, l2: int, l3: int, down: int, psi: float, volume: float):
    """Rows of a long pipe's three inner chambers, eqs. (3)-(8), (14)-(16), (20)-(22).

    Returns the partials of its inflow (up -> l1) and outflow (l3 -> down)
    for the rows of its ends: (dq_in/dp_up, dq_in/dp_l1, dq_out/dp_l3, dq_out/dp_down).
    """
    sh = c[K.SHAPE]
    i_up, i_1 = _throttle(y, up, l1, psi, sh)
    a_1, a_2 = _throttle(y, l1, l2, psi, sh)
    b_2, b_3 = _throttle(y, l2, l3, psi, sh)
    o_3, o_dn = _throttle(y, l3, down, psi, sh)
    inv = 1.0 / volume
    jac[l1, up] = i_up * inv
    jac[l1, l1] = (i_1 - a_1) * inv
    jac[l1, l2] = -a_2 * inv
    jac[l2, l1] = a_1 * inv
    jac[l2, l2] = (a_2 - b_2) * inv
    jac[l2, l3] = -b_3 * inv
    jac[l3, l2] = b_2 * inv
    jac[l3, l3] = (b_3 - o_3) * inv
    jac[l3, down] = -o_dn * inv
    return i_up, i_1, o_3, o_dn


@kernel
def _at(k: int, a: int, b: int, va: float, vb: float) -> float:
    return (va if k == a else 0.0) + (vb if k == b else 0.0)


@kernel
def _channel(psi: float, f: float, df, ga: float, gb: float, flow: float, a: int, b: int):
    """Gradient over VALVE_PRESSURES of q = psi f g(p_a, p_b) for a brake-valve channel [m^3/s].

    ``df``: gradient of the open fraction f; ``flow``: g; ``ga``, ``gb``: dg/dp_a and
    dg/dp_b, at positions ``a`` and ``b`` of VALVE_PRESSURES (-1: the atmosphere, a constant).
    """
    s, fa, fb = psi * flow, psi * f * ga, psi * f * gb
    return (
        s * df[0] + _at(0, a, b, fa, fb),
        s * df[1] + _at(1, a, b, fa, fb),
        s * df[2] + _at(2, a, b, fa, fb),
        s * df[3] + _at(3, a, b, fa, fb),
        s * df[4] + _at(4, a, b, fa, fb),
    )


@kernel
def difference_step(y, i: int, typical, rel_step: float) -> float:
    """The finite-difference step of state i: rel_step max(|y_i|, typical_i), rounded so that
    y_i + step is exact [the unit of state i]. The secants here and the colored finite
    differences of :mod:`emulator.solver.jacobian` take the same steps."""
    return (y[i] + rel_step * max(abs(y[i]), typical[i])) - y[i]


@kernel
def jacobian(y, yh: float, c, typical, rel_step: float, jac) -> None:
    """Write d(rhs)/dy at ``y`` with plunger travel ``yh`` into ``jac`` (pattern entries only).

    ``typical``, ``rel_step``: the states' finite-difference steps, for the relay's secants.
    """
    sh, pa = c[K.SHAPE], c[K.PA]

    # Reservoirs (1), (2), (26) and the long pipes 5, 6, 8, 9 between their ends
    z1_z, z1_l, o5_l, o5_v = _pipe(y, c, jac, S.pz1, S.pl11, S.pl12, S.pl13, S.p11, c[K.PSI5], c[K.VL5])
    z2_z, z2_l, o6_l, o6_v = _pipe(y, c, jac, S.pz2, S.pl21, S.pl22, S.pl23, S.p21, c[K.PSI6], c[K.VL6])
    i8_v, i8_l, o8_l, o8_r = _pipe(y, c, jac, S.p12, S.pl41, S.pl42, S.pl43, S.p4, c[K.PSI8], c[K.VL8])
    i9_v, i9_l, o9_l, o9_w = _pipe(y, c, jac, S.p22, S.pl31, S.pl32, S.pl33, S.pw, c[K.PSI9], c[K.VL9])
    jac[S.pz1, S.pz1] = -z1_z / c[K.VZ1]
    jac[S.pz1, S.pl11] = -z1_l / c[K.VZ1]
    jac[S.pz2, S.pz2] = -z2_z / c[K.VZ2]
    jac[S.pz2, S.pl21] = -z2_l / c[K.VZ2]
    z3_z, z3_1 = _throttle(y, S.pz3, S.p1, c[K.PSI18], sh)
    jac[S.pz3, S.pz3] = -z3_z / c[K.VZ3]
    jac[S.pz3, S.p1] = -z3_1 / c[K.VZ3]

    # Brake valve (9)-(13) with the channels (31)-(44)
    p11, p12, p13, p21, p22 = y[S.p11], y[S.p12], y[S.p13], y[S.p21], y[S.p22]
    y1, y2, gy1, gy2 = brake_valve.displacement_gradients(yh, p11, p12, p13, p21, p22, c)
    fo1, fd1, fo2, fd2 = brake_valve.openings(y1, y2, c)
    so1, sd1, so2, sd2 = brake_valve.opening_slopes(y1, y2, c)
    g_d1, g_o1, g_d2, g_o2 = g(p11, p12, sh), g(p12, pa, sh), g(p21, p22, sh), g(p22, pa, sh)
    d1a, d1b = dg(p11, p12, sh)
    o1a, _ = dg(p12, pa, sh)
    d2a, d2b = dg(p21, p22, sh)
    o2a, _ = dg(p22, pa, sh)
    # positions in VALVE_PRESSURES: p11 0, p12 1, p13 2, p21 3, p22 4
    q_d1 = _channel(c[K.PSI_D1], fd1, brake_valve.scaled(gy1, sd1), d1a, d1b, g_d1, 0, 1)
    q_o1 = _channel(c[K.PSI_O1], fo1, brake_valve.scaled(gy1, so1), o1a, 0.0, g_o1, 1, -1)
    q_d2 = _channel(c[K.PSI_D2], fd2, brake_valve.scaled(gy2, sd2), d2a, d2b, g_d2, 3, 4)
    q_o2 = _channel(c[K.PSI_O2], fo2, brake_valve.scaled(gy2, so2), o2a, 0.0, g_o2, 4, -1)
    t13_12, t13_13 = _throttle(y, S.p12, S.p13, c[K.PSI13], sh)
    inv11, inv12, inv21, inv22 = 1.0 / c[K.V11], 1.0 / c[K.V12], 1.0 / c[K.V21], 1.0 / c[K.V22]
    for k in range(5):
        col = VALVE_PRESSURES[k]
        jac[S.p11, col] = -q_d1[k] * inv11
        jac[S.p12, col] = (q_d1[k] - q_o1[k]) * inv12
        jac[S.p21, col] = -q_d2[k] * inv21
        jac[S.p22, col] = (q_d2[k] - q_o2[k]) * inv22
    jac[S.p11, S.pl13] = o5_l * inv11
    jac[S.p11, S.p11] += o5_v * inv11
    jac[S.p12, S.p12] -= (t13_12 + i8_v) * inv12
    jac[S.p12, S.p13] -= t13_13 * inv12
    jac[S.p12, S.pl41] = -i8_l * inv12
    jac[S.p13, S.p12] = t13_12 / c[K.V13]
    jac[S.p13, S.p13] = t13_13 / c[K.V13]
    jac[S.p21, S.pl23] = o6_l * inv21
    jac[S.p21, S.p21] += o6_v * inv21
    jac[S.p22, S.p22] -= i9_v * inv22
    jac[S.p22, S.pl31] = -i9_l * inv22

    # Openings of the modulators' valves (M1)-(M3) per wheel: (value, d/ds, d/dp_k) of B, I, E
    ob = (
        opening(y, c, 0, VALVE_B, y[S.pk1] - pa),
        opening(y, c, 1, VALVE_B, y[S.pk2] - pa),
        opening(y, c, 2, VALVE_B, y[S.pk3] - pa),
        opening(y, c, 3, VALVE_B, y[S.pk4] - pa),
    )
    oi = (
        opening(y, c, 0, VALVE_I, y[S.pk1] - pa),
        opening(y, c, 1, VALVE_I, y[S.pk2] - pa),
        opening(y, c, 2, VALVE_I, y[S.pk3] - pa),
        opening(y, c, 3, VALVE_I, y[S.pk4] - pa),
    )
    oe = (
        opening(y, c, 0, VALVE_E, y[S.pk1] - pa),
        opening(y, c, 1, VALVE_E, y[S.pk2] - pa),
        opening(y, c, 2, VALVE_E, y[S.pk3] - pa),
        opening(y, c, 3, VALVE_E, y[S.pk4] - pa),
    )

    # Tee (17) with pipes 10, 14 and the backup valves B to S1, S2
    k1_w, k1_k = _throttle(y, S.pw, S.pk1, c[K.PSI10], sh)
    k2_w, k2_k = _throttle(y, S.pw, S.pk2, c[K.PSI14], sh)
    inv_w = 1.0 / c[K.VW]
    jac[S.pw, S.pl33] = o9_l * inv_w
    jac[S.pw, S.pw] = (o9_w - ob[0][0] * k1_w - ob[1][0] * k2_w) * inv_w
    jac[S.pw, S.pk1] = -ob[0][0] * k1_k * inv_w
    jac[S.pw, S.pk2] = -ob[1][0] * k2_k * inv_w
    jac[S.pw, S.sb1] = -ob[0][1] * c[K.PSI10] * g(y[S.pw], y[S.pk1], sh) * inv_w
    jac[S.pw, S.sb2] = -ob[1][1] * c[K.PSI14] * g(y[S.pw], y[S.pk2], sh) * inv_w

    # Relay valve (23)-(25), (46) with pipes 20, 21 to S3, S4
    p1, p2, p4 = y[S.p1], y[S.p2], y[S.p4]
    yr = relay_valve.displacement(p4, p2, c)
    f_in, f_out = relay_valve.openings(yr, p4, p2, c)
    h4, h2 = difference_step(y, S.p4, typical, rel_step), difference_step(y, S.p2, typical, rel_step)
    in_4, out_4, in_2, out_2 = relay_valve.opening_secants(p4, p2, h4, h2, c)
    psi_r = c[K.PSI_R]
    di_1, di_2 = dg(p1, p2, sh)
    oi_2, _ = dg(p2, pa, sh)
    g_di, g_oi = g(p1, p2, sh), g(p2, pa, sh)
    qdi_1 = psi_r * f_in * di_1
    qdi_2 = psi_r * (f_in * di_2 + in_2 * g_di)
    qdi_4 = psi_r * in_4 * g_di
    qoi_2 = psi_r * (f_out * oi_2 + out_2 * g_oi)
    qoi_4 = psi_r * out_4 * g_oi
    k3_2, k3_k = _throttle(y, S.p2, S.pk3, c[K.PSI20], sh)
    k4_2, k4_k = _throttle(y, S.p2, S.pk4, c[K.PSI21], sh)
    inv_r1, inv_r2, inv_r4 = 1.0 / c[K.VR1], 1.0 / c[K.VR2], 1.0 / c[K.VR4]
    jac[S.p4, S.pl43] = o8_l * inv_r4
    jac[S.p4, S.p4] = o8_r * inv_r4
    jac[S.p1, S.pz3] = z3_z * inv_r1
    jac[S.p1, S.p1] = (z3_1 - qdi_1) * inv_r1
    jac[S.p1, S.p2] = -qdi_2 * inv_r1
    jac[S.p1, S.p4] = -qdi_4 * inv_r1
    jac[S.p2, S.p1] = qdi_1 * inv_r2
    jac[S.p2, S.p2] = (qdi_2 - qoi_2 - ob[2][0] * k3_2 - ob[3][0] * k4_2) * inv_r2
    jac[S.p2, S.p4] = (qdi_4 - qoi_4) * inv_r2
    jac[S.p2, S.pk3] = -ob[2][0] * k3_k * inv_r2
    jac[S.p2, S.pk4] = -ob[3][0] * k4_k * inv_r2
    jac[S.p2, S.sb3] = -ob[2][1] * c[K.PSI20] * g(y[S.p2], y[S.pk3], sh) * inv_r2
    jac[S.p2, S.sb4] = -ob[3][1] * c[K.PSI21] * g(y[S.p2], y[S.pk4], sh) * inv_r2

    # Chambers and rods (18), (19), (27)-(30): inflow from the tee or the relay output through B,
    # from the reservoir through I, out through E (M4)
    inflow_up = (k1_w, k2_w, k3_2, k4_2)
    inflow_k = (k1_k, k2_k, k3_k, k4_k)
    psis = (c[K.PSI10], c[K.PSI14], c[K.PSI20], c[K.PSI21])
    psi_i, psi_e = c[VEHICLE0 + KV.PSI_I], c[VEHICLE0 + KV.PSI_E]
    inv_z = (1.0 / c[K.VZ2], 1.0 / c[K.VZ2], 1.0 / c[K.VZ3], 1.0 / c[K.VZ3])
    jac[S.pz2, S.pk1] = 0.0
    jac[S.pz2, S.pk2] = 0.0
    jac[S.pz3, S.pk3] = 0.0
    jac[S.pz3, S.pk4] = 0.0
    for j in range(4):
        k = CHAMBER_INDEX[j]
        xi, vi = S.x1 + j, S.v1 + j
        b = K.CHAMBER0 + j * KC_STRIDE
        pk, x, v = y[k], y[xi], y[vi]
        fe = c[b + KC.FE]
        vol = c[b + KC.V0] + fe * x
        leak = 0.0
        leak_k = 0.0
        if c[LEAK0 + k] != 0.0:
            leak = c[LEAK0 + k] * g(pk, pa, sh)
            leak_k = c[LEAK0 + k] * dg(pk, pa, sh)[0]
        z = INLET_SUPPLY[j]
        q_pipe = psis[j] * g(y[CHAMBER_SUPPLY[j]], pk, sh)
        q_i0, q_e0 = psi_i * g(y[z], pk, sh), psi_e * g(pk, pa, sh)
        di_z, di_k = dg(y[z], pk, sh)
        de_k, _ = dg(pk, pa, sh)
        # the inlet's and exhaust's flows and their partials by p_k (the opening's share included)
        q_i, q_e = oi[j][0] * q_i0, oe[j][0] * q_e0
        qi_k = oi[j][0] * psi_i * di_k + oi[j][2] * q_i0
        qe_k = oe[j][0] * psi_e * de_k + oe[j][2] * q_e0
        net = ob[j][0] * q_pipe + q_i - q_e - leak - pk * fe * v
        jac[k, CHAMBER_SUPPLY[j]] = ob[j][0] * inflow_up[j] / vol
        jac[k, k] = (ob[j][0] * inflow_k[j] + qi_k - qe_k - leak_k - fe * v) / vol
        jac[k, z] = oi[j][0] * psi_i * di_z / vol
        jac[k, S.sb1 + j] = ob[j][1] * q_pipe / vol
        jac[k, S.si1 + j] = oi[j][1] * q_i0 / vol
        jac[k, S.se1 + j] = -oe[j][1] * q_e0 / vol
        jac[z, z] -= oi[j][0] * psi_i * di_z * inv_z[j]
        jac[z, k] = -qi_k * inv_z[j]
        jac[z, S.si1 + j] = -oi[j][1] * q_i0 * inv_z[j]
        jac[k, xi] = -net * fe / (vol * vol)
        jac[k, vi] = -pk * fe / vol
        jac[xi, xi] = 0.0
        jac[xi, vi] = 1.0
        m = c[b + KC.M]
        on_cover = x < 0.0 or x > c[b + KC.S]
        jac[vi, k] = fe / m
        jac[vi, xi] = -(c[b + KC.C] + (c[b + KC.CP] if on_cover else 0.0)) / m
        jac[vi, vi] = -(c[b + KC.BP] if on_cover else 0.0) / m

    # Fault: leak orifices of the fixed-volume chambers
    for i in range(N_PRESSURES):
        if c[LEAK0 + i] != 0.0 and c[VOLUME0 + i] != 0.0:
            jac[i, i] -= c[LEAK0 + i] * dg(y[i], pa, sh)[0] / c[VOLUME0 + i]

    valve_jacobian(y, c, jac)
    if c[VEHICLE0 + KV.IDLE] != 0.0:
        zero_vehicle_rows(None, jac)
    else:
        vehicle_jacobian(y, c, jac)
    drive_jacobian(y, c, jac)
    supply_jacobian(y, c, jac)
