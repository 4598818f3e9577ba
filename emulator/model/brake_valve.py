"""The dual-circuit foot brake valve, eqs. (31)-(44): what the model and its Jacobian call.

The pistons are massless: they sit where the forces balance (quasi-static,
docs/model.md, Foot brake valve). The forces, openings and gradient
arithmetic are in :mod:`emulator.model.valve_algebra`; the case split
(35)-(40), written once in :mod:`emulator.model.valve_tree`, is generated as
values and as values with gradients into :mod:`emulator.model.valve_branches`.
All pressures absolute [Pa], displacements [m], forces [N].
"""

from __future__ import annotations

from emulator.model.valve_algebra import (
    ZERO5,
    clip,
    clipped,
    force_gradients,
    opening_slopes,
    openings,
    piston_forces,
    scaled,
    summed,
)
from emulator.model.valve_branches import (
    displacement_gradients,
    displacements,
    stuck_displacements,
    stuck_gradients,
)

__all__ = [
    "ZERO5",
    "clip",
    "clipped",
    "displacement_gradients",
    "displacements",
    "force_gradients",
    "opening_slopes",
    "openings",
    "piston_forces",
    "scaled",
    "stuck_displacements",
    "stuck_gradients",
    "summed",
]
