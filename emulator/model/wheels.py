"""Wheels, tyres and the longitudinal vehicle (docs/model.md, Vehicle): pure compiled functions.

Units: speeds [m/s], wheel speeds [rad/s], forces [N], torques [N m], pressures
[Pa]. Equation numbers (V1)-(V9) are those of docs/model.md, Vehicle.
"""

from __future__ import annotations

import math

import numpy as np

from emulator.kernel import kernel
from emulator.model.coefficients import KV, VEHICLE0, K
from emulator.model.modulator import CHAMBER_OF_WHEEL
from emulator.model.states import S


@kernel(inline="always")
def brake_torque(p_gauge: float, k_t: float, p_thr: float) -> tuple[float, float]:
    """T_b = k_T max(0, p - p_thr) [N m] of a chamber at gauge pressure ``p_gauge`` [Pa], eq. (V2);
    and dT_b/dp [N m/Pa] (the one-sided derivative at the push-out pressure: 0)."""
    if p_gauge > p_thr:
        return k_t * (p_gauge - p_thr), k_t
    return 0.0, 0.0


@kernel(inline="always")
def regularised_sign(w: float, eps: float) -> tuple[float, float]:
    """sgn_eps(w) = w / sqrt(w^2 + eps^2) and its derivative [s/rad], eq. (V3) [V-6]."""
    root = math.sqrt(w * w + eps * eps)
    return w / root, eps * eps / (root * root * root)


@kernel(inline="always")
def slip(v: float, w: float, r: float, v_eps: float) -> tuple[float, float, float]:
    """Slip lambda = (v - w r) / max(v, v_eps), eq. (V4); and d lambda/dv [s/m], d lambda/dw [s/rad]."""
    if v > v_eps:
        return (v - w * r) / v, w * r / (v * v), -r / v
    return (v - w * r) / v_eps, 1.0 / v_eps, -r / v_eps


@kernel(inline="always")
def burckhardt(lam: float, c1: float, c2: float, c3: float, k_mu: float) -> tuple[float, float]:
    """Friction mu(lambda) = k_mu [c1 (1 - exp(-c2 lambda)) - c3 lambda] for lambda >= 0, odd in
    lambda (a driven wheel pushes), eq. (V5) [V-7]; and d mu/d lambda (even)."""
    a = abs(lam)
    e = math.exp(-c2 * a)
    mu = k_mu * (c1 * (1.0 - e) - c3 * a)
    dmu = k_mu * (c1 * c2 * e - c3)
    return (mu if lam >= 0.0 else -mu), dmu


@kernel(inline="always")
def axle_loads(m: float, g: float, l_f: float, length: float, h: float, a_f: float) -> tuple[float, float]:
    """Normal load of one front and one rear wheel [N] with the load transfer of the (lagged)
    deceleration ``a_f`` [m/s^2], eq. (V7): half of each axle's."""
    lr = length - l_f
    transfer = m * a_f * h / length
    return 0.5 * (m * g * lr / length + transfer), 0.5 * (m * g * l_f / length - transfer)


@kernel(inline="always")
def normal_loads(y, c) -> tuple[float, float]:
    """(V7) at state ``y``: the normal load of one front and one rear wheel [N]."""
    b = VEHICLE0
    return axle_loads(c[b + KV.M], c[b + KV.G], c[b + KV.LF], c[b + KV.L], c[b + KV.H], y[S.af])


@kernel(inline="always")
def wheel_terms(y, c, j: int):
    """Wheel ``j``'s brake torque (V2), slip (V4), friction (V5) and brake sign (V3) at state ``y``,
    each with its derivative: (T_b, dT_b/dp, lambda, dlambda/dv, dlambda/dw, mu, dmu/dlambda, sgn,
    dsgn/dw)."""
    b = VEHICLE0
    tb, dtb = brake_torque(y[CHAMBER_OF_WHEEL[j]] - c[K.PA], c[b + KV.KT0 + j], c[b + KV.P_THR])
    lam, dl_dv, dl_dw = slip(y[S.vx], y[S.w1 + j], c[b + KV.R], c[b + KV.V_EPS])
    mu, dmu = burckhardt(lam, c[b + KV.C1_0 + j], c[b + KV.C2_0 + j], c[b + KV.C3_0 + j], c[b + KV.KMU])
    sg, dsg = regularised_sign(y[S.w1 + j], c[b + KV.EPS_W])
    return tb, dtb, lam, dl_dv, dl_dw, mu, dmu, sg, dsg


@kernel(inline="always")
def static_friction(c1: float, c2: float, c3: float, k_mu: float) -> float:
    """The most a tyre at rest can pull, as a friction coefficient: the peak of (V5) over
    0 < lambda <= 1, at lambda* = ln(c1 c2 / c3) / c2 (or 1 where mu still rises there), [V-10]."""
    lam = 1.0
    if c3 > 0.0 and c1 * c2 > c3:
        lam = min(1.0, math.log(c1 * c2 / c3) / c2)
    return k_mu * (c1 * (1.0 - math.exp(-c2 * lam)) - c3 * lam)


@kernel(inline="always")
def downhill_force(c) -> float:
    """What the grade pulls the vehicle at rest forward beyond its rolling resistance [N]:
    -(f_r m g + m g sin(theta)), eq. (V6) at v = 0; positive only on a downhill steeper than f_r."""
    return -resistance(0.0, c)


@kernel
def holds(y, c) -> bool:
    """True if the brakes and tyres can hold the vehicle at rest against the grade, eq. (V9) [V-10]:
    the downhill force is at most sum_i min(T_b,i / r, mu_s,i F_z,i), each wheel's brake or its tyre,
    whichever gives first."""
    b = VEHICLE0
    need = downhill_force(c)
    fz_front, fz_rear = normal_loads(y, c)
    r = c[b + KV.R]
    can = 0.0
    for j in range(4):
        tb, _ = brake_torque(y[CHAMBER_OF_WHEEL[j]] - c[K.PA], c[b + KV.KT0 + j], c[b + KV.P_THR])
        mu_s = static_friction(c[b + KV.C1_0 + j], c[b + KV.C2_0 + j], c[b + KV.C3_0 + j], c[b + KV.KMU])
        can += min(tb / r, mu_s * (fz_front if j < 2 else fz_rear))
    return can >= need


@kernel(inline="always")
def held_at_rest(y, c) -> bool:
    """The vehicle is held at rest on a downhill (exact stick, [V-10]): it and every wheel stand
    exactly still (as :func:`settle` leaves them), the grade pulls, and the brakes can hold it."""
    if y[S.vx] != 0.0 or downhill_force(c) <= 0.0:
        return False
    for j in range(4):
        if y[S.w1 + j] != 0.0:
            return False
    return holds(y, c)


@kernel
def settle(y, c) -> None:
    """At a frame's start, the vehicle comes to rest (v and every w set to 0 in place, [V-10]) if every
    wheel is slower than v_stick and either

    - it is on a downhill, slower than v_stick, and its brakes can hold it (V9): the regularised brake
      sign (V3) and slip (V4) alone would leave it creeping down at the speed where their viscous
      forces balance the grade (millimetres a second), never at rest; or
    - nothing pulls it downhill and it has stopped (v <= 0): the step that brought it to a stop may
      overshoot to a speed just below 0, which (V6)'s no-reverse rule would then hold, the truck
      creeping backwards at it (fractions of a millimetre a second) with its wheels turning back."""
    b = VEHICLE0
    v_stick = c[b + KV.V_STICK]
    for j in range(4):
        if abs(y[S.w1 + j]) * c[b + KV.R] > v_stick:
            return
    if downhill_force(c) <= 0.0:
        if y[S.vx] > 0.0:
            return
    elif y[S.vx] > v_stick or not holds(y, c):
        return
    y[S.vx] = 0.0  # (at rest already, it stays so: the same zeros)
    for j in range(4):
        y[S.w1 + j] = 0.0


@kernel
def vehicle_rates(y, c, out) -> None:
    """dy/dt of the wheels (V1), the vehicle's speed (V6), distance and lagged deceleration (V8);
    held at rest on a grade ([V-10]), the wheels and the speed stand still."""
    b = VEHICLE0
    v, a_f, r = y[S.vx], y[S.af], c[b + KV.R]
    if held_at_rest(y, c):
        for j in range(4):
            out[S.w1 + j] = 0.0
        out[S.vx] = 0.0
        out[S.dist] = 0.0
        out[S.af] = -a_f / c[b + KV.TAU_P]
        return
    fz_front, fz_rear = normal_loads(y, c)
    forces = 0.0
    for j in range(4):
        tb, _, _, _, _, mu, _, sg, _ = wheel_terms(y, c, j)
        fx = mu * (fz_front if j < 2 else fz_rear)
        out[S.w1 + j] = (fx * r - tb * sg) / c[b + KV.J0 + j]
        forces += fx
    dv = -(forces + resistance(v, c)) / c[b + KV.M]
    if v <= 0.0 and dv < 0.0:  # it stops; it does not reverse
        dv = 0.0
    out[S.vx] = dv
    out[S.dist] = v if v > 0.0 else 0.0  # a step's overshoot below 0 is no way back (V6)
    out[S.af] = (-dv - a_f) / c[b + KV.TAU_P]


@kernel(inline="always")
def resistance(v: float, c) -> float:
    """Rolling, aerodynamic and grade resistance [N], eq. (V6):
    f_r m g + 1/2 rho c_d A v|v| + m g sin(theta)."""
    b = VEHICLE0
    mg = c[b + KV.M] * c[b + KV.G]
    return c[b + KV.FR] * mg + c[b + KV.DRAG] * v * abs(v) + mg * c[b + KV.SIN_GRADE]


@kernel
def vehicle_jacobian(y, c, jac) -> None:
    """Rows of the wheels, the vehicle's speed, distance and lagged deceleration in d(rhs)/dy."""
    b = VEHICLE0
    m, r = c[b + KV.M], c[b + KV.R]
    v = y[S.vx]
    if held_at_rest(y, c):  # [V-10]: every rate but the pitch lag's is 0 where it holds
        _held_jacobian(c, jac)
        return
    fz_front, fz_rear = normal_loads(y, c)
    dfz = 0.5 * m * c[b + KV.H] / c[b + KV.L]  # d F_z / d a_f of a front wheel (a rear one: -)
    forces = 0.0
    df_dv = 0.0
    df_daf = 0.0
    for j in range(4):
        wi = S.w1 + j
        k = CHAMBER_OF_WHEEL[j]
        tb, dtb, _, dl_dv, dl_dw, mu, dmu, sg, dsg = wheel_terms(y, c, j)
        fz, dfz_j = (fz_front, dfz) if j < 2 else (fz_rear, -dfz)
        inv_j = 1.0 / c[b + KV.J0 + j]
        jac[wi, k] = -dtb * sg * inv_j
        jac[wi, wi] = (r * fz * dmu * dl_dw - tb * dsg) * inv_j
        jac[wi, S.vx] = r * fz * dmu * dl_dv * inv_j
        jac[wi, S.af] = r * mu * dfz_j * inv_j
        forces += mu * fz
        jac[S.vx, wi] = fz * dmu * dl_dw  # d F_x / d w, scaled below
        df_dv += fz * dmu * dl_dv
        df_daf += mu * dfz_j
    dv = -(forces + resistance(v, c)) / m
    held = v <= 0.0 and dv < 0.0
    inv_m = 0.0 if held else 1.0 / m
    inv_tau = 1.0 / c[b + KV.TAU_P]
    for j in range(4):
        df_dw = jac[S.vx, S.w1 + j]
        jac[S.vx, S.w1 + j] = -df_dw * inv_m
        jac[S.af, S.w1 + j] = df_dw * inv_m * inv_tau
    dv_dv = -(df_dv + 2.0 * c[b + KV.DRAG] * abs(v)) * inv_m
    dv_daf = -df_daf * inv_m
    jac[S.vx, S.vx] = dv_dv
    jac[S.vx, S.af] = dv_daf
    jac[S.dist, S.vx] = 1.0 if v > 0.0 else 0.0
    jac[S.dist, S.dist] = 0.0
    jac[S.af, S.vx] = -dv_dv * inv_tau
    jac[S.af, S.af] = (-dv_daf - 1.0) * inv_tau


@kernel
def _held_jacobian(c, jac) -> None:
    """:func:`vehicle_jacobian` while :func:`held_at_rest`: dv/dt = dw/dt = 0, dx/dt = v,
    da_f/dt = -a_f / tau_p; the idle vehicle's zeros but for those two."""
    zero_vehicle_rows(None, jac)
    jac[S.dist, S.vx] = 1.0
    jac[S.af, S.af] = -1.0 / c[VEHICLE0 + KV.TAU_P]


@kernel
def truth_rows(y, c):
    """Per row of states ``y`` (rows x states), per wheel: slip lambda, friction mu and brake torque
    T_b [N m], eqs. (V2), (V4), (V5): columns 0-3 lambda, 4-7 mu, 8-11 T_b (fl, fr, rl, rr); column
    12 the vehicle's acceleration dv/dt [m/s^2], eq. (V6)."""
    out = np.empty((y.shape[0], 13))
    rates = np.zeros(y.shape[1])
    for n in range(y.shape[0]):
        vehicle_rates(y[n], c, rates)
        out[n, 12] = rates[S.vx]
        for j in range(4):
            tb, _, lam, _, _, mu, _, _, _ = wheel_terms(y[n], c, j)
            out[n, j], out[n, 4 + j], out[n, 8 + j] = lam, mu, tb
    return out


@kernel
def vehicle_idle(y, c) -> float:
    """1.0 if the vehicle stands (v = 0, every wheel at 0, no grade to roll it) with every solenoid
    de-energised, free and at rest (B open, I and E closed): then every rate of the vehicle's states
    is an exact zero, and stays so over a frame whose inputs are held. Else 0.0."""
    b = VEHICLE0
    if y[S.vx] != 0.0 or y[S.af] != 0.0 or resistance(0.0, c) < 0.0:
        return 0.0
    for j in range(4):
        if y[S.w1 + j] != 0.0 or c[b + KV.CMD0 + j] != 0.0 or c[b + KV.MODE0 + j] != 0.0:
            return 0.0
        if y[S.sb1 + j] != 1.0 or y[S.si1 + j] != 0.0 or y[S.se1 + j] != 0.0:
            return 0.0
    for i in range(12):
        if c[b + KV.STUCK0 + i] != -1.0:
            return 0.0
    return 1.0


@kernel
def zero_vehicle_rows(out, jac) -> None:
    """The vehicle's rates (into ``out``, or None) and Jacobian rows (into ``jac``, or None) while it
    is idle: zeros, and the valves' own lag on their diagonals' behalf left to :func:`valve_jacobian`."""
    if out is not None:
        for i in range(S.w1, S.se4 + 1):
            out[i] = 0.0
    if jac is not None:
        for j in range(4):
            wi = S.w1 + j
            jac[wi, CHAMBER_OF_WHEEL[j]] = 0.0
            jac[wi, wi] = 0.0
            jac[wi, S.vx] = 0.0
            jac[wi, S.af] = 0.0
            jac[S.vx, wi] = 0.0
            jac[S.af, wi] = 0.0
        jac[S.vx, S.vx] = 0.0
        jac[S.vx, S.af] = 0.0
        jac[S.dist, S.vx] = 0.0
        jac[S.dist, S.dist] = 0.0
        jac[S.af, S.vx] = 0.0
        jac[S.af, S.af] = 0.0


def vehicle_at(y: np.ndarray, c: np.ndarray, v_mps: float) -> None:
    """Put the vehicle of state ``y`` at ``v_mps`` [m/s], in place: every wheel rolling (w = v / r),
    distance and lagged deceleration 0 (docs/model.md, States); the brake's and valves' states stay."""
    if not v_mps >= 0.0:
        raise ValueError(f"vehicle speed {v_mps!r} m/s: expected 0 or more")
    y[S.vx] = v_mps
    for wheel in (S.w1, S.w2, S.w3, S.w4):
        y[wheel] = v_mps / c[VEHICLE0 + KV.R]
    y[S.dist] = 0.0
    y[S.af] = 0.0
