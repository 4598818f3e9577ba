"""Brake chambers S1..S4: variable volume and rod motion, eqs. (18)-(19), (27)-(30)."""

from __future__ import annotations

from emulator.kernel import kernel
from emulator.model.coefficients import KC, KC_STRIDE, K


@kernel
def volume(x: float, c, j: int) -> float:
    """Chamber volume V0 + F_e x [m^3] of chamber j (0..3) at rod stroke ``x`` [m]."""
    b = K.CHAMBER0 + j * KC_STRIDE
    return c[b + KC.V0] + c[b + KC.FE] * x


@kernel
def pressure_rate(inflow: float, pk: float, x: float, v: float, c, j: int) -> float:
    """dpk/dt [Pa/s] of chamber j, eqs. (18), (19), (27), (28).

    ``inflow``: psi g(p_in, pk) through its pipe [Pa m^3/s]; ``pk`` [Pa];
    ``x`` [m], ``v`` [m/s] of its rod.
    """
    b = K.CHAMBER0 + j * KC_STRIDE
    fe = c[b + KC.FE]
    return (inflow - pk * fe * v) / (c[b + KC.V0] + fe * x)


@kernel
def rod_acceleration(pk: float, x: float, v: float, pa: float, c, j: int) -> float:
    """dv/dt [m/s^2] of rod j, eq. (30).

    Membrane force (pk - pa) F_e against the return spring c x and the load
    P; below 0 and beyond the stroke s the covers add stiffness c_p and
    damping b_p.
    """
    b = K.CHAMBER0 + j * KC_STRIDE
    force = (pk - pa) * c[b + KC.FE] - c[b + KC.C] * x - c[b + KC.P]
    if x < 0.0:
        force -= c[b + KC.CP] * x + c[b + KC.BP] * v
    elif x > c[b + KC.S]:
        force -= c[b + KC.CP] * (x - c[b + KC.S]) + c[b + KC.BP] * v
    return force / c[b + KC.M]
