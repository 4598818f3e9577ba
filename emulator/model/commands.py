"""What a wheel's modulator may be commanded: the one rule of the bus and of the offline inputs.

Command bits 0-7 (1 B backup, 2 I inlet, 4 E exhaust; docs/model.md, Modulator), but never the
inlet and the exhaust energised at once (6, 7): the chamber would blow supply air straight to the
atmosphere. On the bus that is VALVE_COMMANDS' range (0-5 in the DBC), checked by the receiver;
offline, ``--valves`` files and scenario valve files are refused with the same reason.
"""

from __future__ import annotations

from emulator.model.modulator import BIT_E, BIT_I

#: Every value the three bits can take.
BITS = range(8)


def refusal(bits: int) -> str | None:
    """Why ``bits`` cannot be a modulator's command, or None if it can."""
    if bits not in BITS:
        return "expected command bits 0-7 (1 B, 2 I, 4 E)"
    if bits & BIT_I and bits & BIT_E:
        return "inlet and exhaust at once (6, 7) are refused, as the bus refuses them"
    return None
