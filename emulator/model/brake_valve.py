"""The dual-circuit foot brake valve: piston forces and displacements (31)-(44).

The pistons are massless: they sit where the forces balance (quasi-static,
docs/model.md, Foot brake valve). All pressures absolute [Pa], displacements [m], forces
[N]; ``c`` is the coefficient vector of :mod:`emulator.model.coefficients`.
"""

from __future__ import annotations

from numba import njit

from emulator.model.coefficients import K


@njit(cache=True)
def clip(x: float, low: float, high: float) -> float:
    """``x`` limited to [low, high]."""
    return min(max(x, low), high)


@njit(cache=True)
def piston_forces(
    p11: float, p12: float, p13: float, p21: float, p22: float, c
) -> tuple[float, float, float, float]:
    """Fs1..Fs4 [N], eqs. (41)-(44) with the areas of [A-4].

    Fs1 = F10 + A12 (p12 - pa); Fs2 = F20 + A22 (p22 - pa) - A21 (p13 - pa);
    Fs3 = F30 - c3 a1 + A31 p11 - A32 p12; Fs4 = F40 - c4 a2 + A41 p21 - A42 p22.
    """
    pa = c[K.PA]
    fs1 = c[K.F10] + c[K.A12] * (p12 - pa)
    fs2 = c[K.F20] + c[K.A22] * (p22 - pa) - c[K.A21] * (p13 - pa)
    fs3 = c[K.F30] - c[K.C3] * c[K.CA1] + c[K.A31] * p11 - c[K.A32] * p12
    fs4 = c[K.F40] - c[K.C4] * c[K.CA2] + c[K.A41] * p21 - c[K.A42] * p22
    return fs1, fs2, fs3, fs4


@njit(cache=True)
def displacements(
    yh: float, p11: float, p12: float, p13: float, p21: float, p22: float, c
) -> tuple[float, float]:
    """Piston displacements y1, y2 [m] for plunger travel ``yh`` [m], eqs. (35)-(40).

    Section 1 (35)-(36), section 2 (39)-(40): free piston, then inlet poppet
    engaged after the clearance a; the clip to a is the lap position. Then
    push-through (37)-(38) with the c*a3 terms of [A-5]: when piston 1
    reaches piston 2 (y1 >= y2 + a3) they move together, y2 = y1 - a3.

    Correction to the restated push-through [A-5] (docs/model.md): an engaged inlet poppet holds the pistons
    at its lap (y1 >= a1, y2 >= a2), as the clips of (36) and (40) do for
    each section alone. The restated push-through omits these clips, so its
    engaged branch can return y2 < a2 (exhaust open) while applying the
    force of a poppet the piston no longer touches.
    """
    ch, c1, c2, c3, c4 = c[K.CH], c[K.C1], c[K.C2], c[K.C3], c[K.C4]
    a1, a2, a3 = c[K.CA1], c[K.CA2], c[K.CA3]
    q1, q2 = c[K.Q1], c[K.Q2]
    fs1, fs2, fs3, fs4 = piston_forces(p11, p12, p13, p21, p22, c)
    drive = ch * yh

    y = (drive - fs1) / (ch + c1)  # (35)
    if y < a1:
        y1 = max(y, 0.0)
    else:
        y1 = clip((drive - fs1 - fs3) / (ch + c1 + c3), a1, q1)  # (36)

    y = -fs2 / c2  # (39)
    if y < a2:
        y2 = max(y, 0.0)
    else:
        y2 = clip((-fs2 - fs4) / (c2 + c4), a2, q2)  # (40)

    if c[K.Y1_FIXED_ON] != 0.0 or c[K.Y2_FIXED_ON] != 0.0:
        return stuck_displacements(y1, y2, c)

    if y1 >= y2 + a3:  # section 1 carries section 2 along
        num = drive - fs1 - fs2 + c2 * a3
        den = ch + c1 + c2
        low = 0.0
        inlet1 = y1 >= a1
        if inlet1:  # inlet 1 engaged (37)
            num -= fs3
            den += c3
            low = a1  # its lap, as in (36): engaged means y1 >= a1
        yc = num / den
        if yc - a3 >= a2:  # inlet 2 engaged (38)
            yc = (num - fs4 + c4 * a3) / (den + c4)
            low = max(low, a2 + a3)  # its lap, as in (40): engaged means y2 >= a2
        yc = max(yc, low)  # correction to the restated push-through, see test_brake_valve.py
        if yc >= y2 + a3:  # contact holds
            y1 = min(yc, q1)
            y2 = clip(y1 - a3, 0.0, q2)
    return y1, y2


@njit(cache=True)
def stuck_displacements(y1: float, y2: float, c) -> tuple[float, float]:
    """y1, y2 [m] when a piston is stuck (a fault, not in the paper).

    ``y1``, ``y2``: each section's own displacement, (35)-(36) and (39)-(40).
    A stuck piston stays where the fault holds it; to the other piston it is
    a wall: piston 1 cannot advance beyond contact (y1 <= y2 + a3) with a
    stuck piston 2, and a stuck piston 1 holds piston 2 at y2 >= y1 - a3.
    """
    a3 = c[K.CA3]
    if c[K.Y1_FIXED_ON] != 0.0 and c[K.Y2_FIXED_ON] != 0.0:
        return c[K.Y1_FIXED], c[K.Y2_FIXED]
    if c[K.Y2_FIXED_ON] != 0.0:
        y2 = c[K.Y2_FIXED]
        return min(y1, y2 + a3), y2
    y1 = c[K.Y1_FIXED]
    return y1, clip(max(y2, y1 - a3), 0.0, c[K.Q2])


@njit(cache=True)
def openings(y1: float, y2: float, c) -> tuple[float, float, float, float]:
    """Open fractions of the channels, eqs. (31)-(34) [-].

    Returns (f_o1, f_d1, f_o2, f_d2) as fractions of f_max: exhaust
    y31/a1 and inlet y32/q3 of section 1, y41/a2 and y42/q4 of section 2.
    """
    a1, a2, q3, q4 = c[K.CA1], c[K.CA2], c[K.Q3], c[K.Q4]
    y31 = clip(a1 - y1, 0.0, a1)
    y32 = clip(y1 - a1, 0.0, q3)
    y41 = clip(a2 - y2, 0.0, a2)
    y42 = clip(y2 - a2, 0.0, q4)
    return y31 / a1, y32 / q3, y41 / a2, y42 / q4


# Gradients for the analytic Jacobian. The displacements are piecewise linear in the five valve
# pressures; along the same branches as displacements(), each value carries its gradient with
# respect to (p11, p12, p13, p21, p22) [m/Pa] as a 5-tuple.

ZERO5 = (0.0, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True)
def scaled(g, k: float):
    """The 5-tuple ``g`` times ``k``."""
    return (g[0] * k, g[1] * k, g[2] * k, g[3] * k, g[4] * k)


@njit(cache=True)
def summed(g, h):
    """The 5-tuples ``g`` + ``h``."""
    return (g[0] + h[0], g[1] + h[1], g[2] + h[2], g[3] + h[3], g[4] + h[4])


@njit(cache=True)
def clipped(x: float, gx, low: float, high: float):
    """clip(x, low, high) and its gradient: zero where a bound holds."""
    if x < low:
        return low, ZERO5
    if x > high:
        return high, ZERO5
    return x, gx


@njit(cache=True)
def force_gradients(c):
    """Gradients of Fs1..Fs4 of :func:`piston_forces` over (p11, p12, p13, p21, p22) [m^2]."""
    return (
        (0.0, c[K.A12], 0.0, 0.0, 0.0),
        (0.0, 0.0, -c[K.A21], 0.0, c[K.A22]),
        (c[K.A31], -c[K.A32], 0.0, 0.0, 0.0),
        (0.0, 0.0, 0.0, c[K.A41], -c[K.A42]),
    )


@njit(cache=True)
def displacement_gradients(yh: float, p11: float, p12: float, p13: float, p21: float, p22: float, c):
    """(y1, y2, dy1/dp, dy2/dp): :func:`displacements` and their gradients over
    (p11, p12, p13, p21, p22) [m/Pa], branch for branch as displacements() decides."""
    ch, c1, c2, c3, c4 = c[K.CH], c[K.C1], c[K.C2], c[K.C3], c[K.C4]
    a1, a2, a3 = c[K.CA1], c[K.CA2], c[K.CA3]
    q1, q2 = c[K.Q1], c[K.Q2]
    fs1, fs2, fs3, fs4 = piston_forces(p11, p12, p13, p21, p22, c)
    gf1, gf2, gf3, gf4 = force_gradients(c)
    drive = ch * yh

    y = (drive - fs1) / (ch + c1)  # (35)
    if y < a1:
        y1, g1 = (y, scaled(gf1, -1.0 / (ch + c1))) if y > 0.0 else (0.0, ZERO5)
    else:
        y = (drive - fs1 - fs3) / (ch + c1 + c3)  # (36)
        y1, g1 = clipped(y, scaled(summed(gf1, gf3), -1.0 / (ch + c1 + c3)), a1, q1)

    y = -fs2 / c2  # (39)
    if y < a2:
        y2, g2 = (y, scaled(gf2, -1.0 / c2)) if y > 0.0 else (0.0, ZERO5)
    else:
        y = (-fs2 - fs4) / (c2 + c4)  # (40)
        y2, g2 = clipped(y, scaled(summed(gf2, gf4), -1.0 / (c2 + c4)), a2, q2)

    if c[K.Y1_FIXED_ON] != 0.0 or c[K.Y2_FIXED_ON] != 0.0:
        return stuck_gradients(y1, y2, g1, g2, c)

    if y1 >= y2 + a3:  # push-through (37), (38)
        num = drive - fs1 - fs2 + c2 * a3
        gnum = scaled(summed(gf1, gf2), -1.0)
        den = ch + c1 + c2
        low = 0.0
        if y1 >= a1:
            num -= fs3
            gnum = summed(gnum, scaled(gf3, -1.0))
            den += c3
            low = a1
        yc = num / den
        gyc = scaled(gnum, 1.0 / den)
        if yc - a3 >= a2:
            yc = (num - fs4 + c4 * a3) / (den + c4)
            gyc = scaled(summed(gnum, scaled(gf4, -1.0)), 1.0 / (den + c4))
            low = max(low, a2 + a3)
        if yc <= low:
            yc, gyc = low, ZERO5
        if yc >= y2 + a3:
            y1, g1 = (yc, gyc) if yc < q1 else (q1, ZERO5)
            y2, g2 = clipped(y1 - a3, g1, 0.0, q2)
    return y1, y2, g1, g2


@njit(cache=True)
def stuck_gradients(y1: float, y2: float, g1, g2, c):
    """:func:`stuck_displacements` with the gradients of :func:`displacement_gradients`."""
    a3 = c[K.CA3]
    if c[K.Y1_FIXED_ON] != 0.0 and c[K.Y2_FIXED_ON] != 0.0:
        return c[K.Y1_FIXED], c[K.Y2_FIXED], ZERO5, ZERO5
    if c[K.Y2_FIXED_ON] != 0.0:
        y2 = c[K.Y2_FIXED]
        if y1 < y2 + a3:
            return y1, y2, g1, ZERO5
        return y2 + a3, y2, ZERO5, ZERO5
    y1 = c[K.Y1_FIXED]
    if y2 < y1 - a3:
        y2, g2 = y1 - a3, ZERO5
    y2, g2 = clipped(y2, g2, 0.0, c[K.Q2])
    return y1, y2, ZERO5, g2


@njit(cache=True)
def opening_slopes(y1: float, y2: float, c) -> tuple[float, float, float, float]:
    """d/dy of the open fractions of :func:`openings` [1/m]: (dfo1/dy1, dfd1/dy1, dfo2/dy2, dfd2/dy2)."""
    a1, a2, q3, q4 = c[K.CA1], c[K.CA2], c[K.Q3], c[K.Q4]
    so1 = -1.0 / a1 if 0.0 < y1 < a1 else 0.0
    sd1 = 1.0 / q3 if a1 < y1 < a1 + q3 else 0.0
    so2 = -1.0 / a2 if 0.0 < y2 < a2 else 0.0
    sd2 = 1.0 / q4 if a2 < y2 < a2 + q4 else 0.0
    return so1, sd1, so2, sd2
