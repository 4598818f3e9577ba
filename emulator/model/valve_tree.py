"""The foot brake valve's case split, (35)-(40) with push-through and the stuck-piston faults, once.

The right-hand side needs the piston displacements y1, y2; the analytic
Jacobian needs them with their gradients over (p11, p12, p13, p21, p22).
Both follow the same branches, so the branches are written once, here, and
:mod:`emulator.model.valve_codegen` generates the two specialisations into
:mod:`emulator.model.valve_branches`: a line ending in ``#@v`` belongs to the
values only, a line ending in ``#@g`` to the gradients only, every other
line to both. The right-hand side thus pays nothing for the gradients, and
a change to a branch (such as the correction below) is made in one place.
``tests/test_valve_codegen.py`` checks that the generated file is current.
"""

from __future__ import annotations

#: The template: the values' and the gradients' functions in one text.
TREE = '''
@kernel
def displacements(  #@v
    yh: float, p11: float, p12: float, p13: float, p21: float, p22: float, c  #@v
) -> tuple[float, float]:  #@v
def displacement_gradients(yh: float, p11: float, p12: float, p13: float, p21: float, p22: float, c):  #@g
    """Piston displacements y1, y2 [m] for plunger travel ``yh`` [m], eqs. (35)-(40).  #@v
    """(y1, y2, dy1/dp, dy2/dp): the piston displacements y1, y2 [m] for plunger travel ``yh`` [m],  #@g
    eqs. (35)-(40), and their gradients over (p11, p12, p13, p21, p22) [m/Pa].  #@g

    Section 1 (35)-(36), section 2 (39)-(40): free piston, then inlet poppet
    engaged after the clearance a; the clip to a is the lap position. Then
    push-through (37)-(38) with the c*a3 terms of [A-5]: when piston 1
    reaches piston 2 (y1 >= y2 + a3) they move together, y2 = y1 - a3.

    Correction to the restated push-through [A-5] (docs/model.md): an engaged
    inlet poppet holds the pistons at its lap (y1 >= a1, y2 >= a2), as the
    clips of (36) and (40) do for each section alone. The restated
    push-through omits these clips, so its engaged branch can return y2 < a2
    (exhaust open) while applying the force of a poppet the piston no longer
    touches.
    """
    ch, c1, c2, c3, c4 = c[K.CH], c[K.C1], c[K.C2], c[K.C3], c[K.C4]
    a1, a2, a3 = c[K.CA1], c[K.CA2], c[K.CA3]
    q1, q2 = c[K.Q1], c[K.Q2]
    fs1, fs2, fs3, fs4 = piston_forces(p11, p12, p13, p21, p22, c)
    gf1, gf2, gf3, gf4 = force_gradients(c)  #@g
    drive = ch * yh

    y = (drive - fs1) / (ch + c1)  # (35)
    if y < a1:
        y1 = max(y, 0.0)  #@v
        y1, g1 = (y, scaled(gf1, -1.0 / (ch + c1))) if y > 0.0 else (0.0, ZERO5)  #@g
    else:
        y1 = clip((drive - fs1 - fs3) / (ch + c1 + c3), a1, q1)  # (36)  #@v
        y = (drive - fs1 - fs3) / (ch + c1 + c3)  # (36)  #@g
        y1, g1 = clipped(y, scaled(summed(gf1, gf3), -1.0 / (ch + c1 + c3)), a1, q1)  #@g

    y = -fs2 / c2  # (39)
    if y < a2:
        y2 = max(y, 0.0)  #@v
        y2, g2 = (y, scaled(gf2, -1.0 / c2)) if y > 0.0 else (0.0, ZERO5)  #@g
    else:
        y2 = clip((-fs2 - fs4) / (c2 + c4), a2, q2)  # (40)  #@v
        y = (-fs2 - fs4) / (c2 + c4)  # (40)  #@g
        y2, g2 = clipped(y, scaled(summed(gf2, gf4), -1.0 / (c2 + c4)), a2, q2)  #@g

    if c[K.Y1_FIXED_ON] != 0.0 or c[K.Y2_FIXED_ON] != 0.0:
        return stuck_displacements(y1, y2, c)  #@v
        return stuck_gradients(y1, y2, g1, g2, c)  #@g

    if y1 >= y2 + a3:  # section 1 carries section 2 along: push-through (37), (38)
        num = drive - fs1 - fs2 + c2 * a3
        gnum = scaled(summed(gf1, gf2), -1.0)  #@g
        den = ch + c1 + c2
        low = 0.0
        if y1 >= a1:  # inlet 1 engaged (37)
            num -= fs3
            gnum = summed(gnum, scaled(gf3, -1.0))  #@g
            den += c3
            low = a1  # its lap, as in (36): engaged means y1 >= a1
        yc = num / den
        gyc = scaled(gnum, 1.0 / den)  #@g
        if yc - a3 >= a2:  # inlet 2 engaged (38)
            yc = (num - fs4 + c4 * a3) / (den + c4)
            gyc = scaled(summed(gnum, scaled(gf4, -1.0)), 1.0 / (den + c4))  #@g
            low = max(low, a2 + a3)  # its lap, as in (40): engaged means y2 >= a2
        yc = max(yc, low)  # the correction of [A-5]: an engaged poppet holds its lap  #@v
        if yc <= low:  # the correction of [A-5]: an engaged poppet holds its lap  #@g
            yc, gyc = low, ZERO5  #@g
        if yc >= y2 + a3:  # contact holds
            y1 = min(yc, q1)  #@v
            y2 = clip(y1 - a3, 0.0, q2)  #@v
            y1, g1 = (yc, gyc) if yc < q1 else (q1, ZERO5)  #@g
            y2, g2 = clipped(y1 - a3, g1, 0.0, q2)  #@g
    return y1, y2  #@v
    return y1, y2, g1, g2  #@g


@kernel
def stuck_displacements(y1: float, y2: float, c) -> tuple[float, float]:  #@v
def stuck_gradients(y1: float, y2: float, g1, g2, c):  #@g
    """y1, y2 [m] when a piston is stuck (a fault, not in the paper).  #@v
    """y1, y2 [m] and their gradients when a piston is stuck (a fault, not in the paper).  #@g

    ``y1``, ``y2``: each section's own displacement, (35)-(36) and (39)-(40).
    A stuck piston stays where the fault holds it; to the other piston it is
    a wall: piston 1 cannot advance beyond contact (y1 <= y2 + a3) with a
    stuck piston 2, and a stuck piston 1 holds piston 2 at y2 >= y1 - a3.
    """
    a3 = c[K.CA3]
    if c[K.Y1_FIXED_ON] != 0.0 and c[K.Y2_FIXED_ON] != 0.0:
        return c[K.Y1_FIXED], c[K.Y2_FIXED]  #@v
        return c[K.Y1_FIXED], c[K.Y2_FIXED], ZERO5, ZERO5  #@g
    if c[K.Y2_FIXED_ON] != 0.0:
        y2 = c[K.Y2_FIXED]
        return min(y1, y2 + a3), y2  #@v
        if y1 < y2 + a3:  #@g
            return y1, y2, g1, ZERO5  #@g
        return y2 + a3, y2, ZERO5, ZERO5  #@g
    y1 = c[K.Y1_FIXED]
    return y1, clip(max(y2, y1 - a3), 0.0, c[K.Q2])  #@v
    if y2 < y1 - a3:  #@g
        y2, g2 = y1 - a3, ZERO5  #@g
    y2, g2 = clipped(y2, g2, 0.0, c[K.Q2])  #@g
    return y1, y2, ZERO5, g2  #@g
'''
