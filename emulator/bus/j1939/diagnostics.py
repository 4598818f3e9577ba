"""J1939-73 diagnostics of the emulator's node: DM1 (active DTCs), DM2 (previously active), DM11 (clear).

A DTC is an SPN (19 bits), an FMI (5 bits) and an occurrence count (7 bits),
packed in 4 bytes with the SPN conversion method bit 0 (J1939-73 version 4):
SPN bits 0-7, SPN bits 8-15, SPN bits 16-18 in the top 3 bits with the FMI
below, then CM and OC. A DM1/DM2 payload is the lamp status byte, the flash
byte, and the DTCs; with no DTC, one all-zero DTC (``00 FF 00 00 00 00 FF
FF``); a single DTC is padded with 0xFF to 8 bytes, more go by BAM.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from enum import IntFlag

PGN_DM1 = 65226  # 0xFECA
PGN_DM2 = 65227  # 0xFECB
PGN_DM11 = 65235  # 0xFED3
#: Occurrence counts saturate at 126 (127: not available).
MAX_OCCURRENCES = 126
#: Lamp fields of the lamp byte (2 bits each; 01 on): MIL 7-6, red stop 5-4, amber warning 3-2, protect 1-0.
LAMP_SHIFT = {"mil": 6, "red_stop": 4, "amber_warning": 2, "protect": 0}
#: Flash byte: 11 for every lamp, "unavailable / do not flash".
NO_FLASH = 0xFF
SPN_MAX = (1 << 19) - 1


class Lamp(IntFlag):
    AMBER_WARNING = 1
    RED_STOP = 2


@dataclass(frozen=True)
class Dtc:
    spn: int
    fmi: int
    lamp: Lamp = Lamp.AMBER_WARNING

    def __post_init__(self) -> None:
        if not 0 <= self.spn <= SPN_MAX or not 0 <= self.fmi <= 31:
            raise ValueError(f"DTC SPN {self.spn} FMI {self.fmi}: SPN is 19 bits, FMI 0-31")

    @property
    def key(self) -> tuple[int, int]:
        return self.spn, self.fmi


def dtc_bytes(spn: int, fmi: int, occurrences: int) -> bytes:
    """The 4 bytes of one DTC (conversion method 0)."""
    return bytes(
        [
            spn & 0xFF,
            (spn >> 8) & 0xFF,
            ((spn >> 16) & 0x7) << 5 | (fmi & 0x1F),
            min(occurrences, MAX_OCCURRENCES) & 0x7F,
        ]
    )


def decode_dtcs(payload: bytes) -> list[tuple[int, int, int]]:
    """(SPN, FMI, occurrence count) of each DTC in a DM1/DM2 payload (the all-zero one is none)."""
    out = []
    for k in range(2, len(payload) - 3, 4):
        b = payload[k : k + 4]
        if b == b"\0\0\0\0" or b == b"\xff\xff\xff\xff":
            continue
        out.append((b[0] | b[1] << 8 | (b[2] >> 5) << 16, b[2] & 0x1F, b[3] & 0x7F))
    return out


def payload(entries: Iterable[tuple[Dtc, int]], lamps: Lamp) -> bytes:
    """A DM1/DM2 payload: lamps, flash, and each (DTC, occurrence count)."""
    lamp = 0
    if lamps & Lamp.RED_STOP:
        lamp |= 1 << LAMP_SHIFT["red_stop"]
    if lamps & Lamp.AMBER_WARNING:
        lamp |= 1 << LAMP_SHIFT["amber_warning"]
    body = b"".join(dtc_bytes(d.spn, d.fmi, oc) for d, oc in entries)
    data = bytes([lamp, NO_FLASH]) + (body or bytes(4))
    return data.ljust(8, b"\xff")


@dataclass
class Diagnostics:
    """Active and previously active DTCs, with their occurrence counts."""

    active: dict[tuple[int, int], Dtc] = field(default_factory=dict)
    previous: dict[tuple[int, int], Dtc] = field(default_factory=dict)
    occurrences: dict[tuple[int, int], int] = field(default_factory=dict)

    def update(self, dtcs: Iterable[Dtc]) -> None:
        """The DTCs active now: new ones count an occurrence, ended ones become previously active."""
        now = {d.key: d for d in dtcs}
        for key in now:
            if key not in self.active:
                self.occurrences[key] = self.occurrences.get(key, 0) + 1
                self.previous.pop(key, None)
        for key, d in self.active.items():
            if key not in now:
                self.previous[key] = d
        self.active = now

    def dm1(self) -> bytes:
        lamps = Lamp(0)
        for d in self.active.values():
            lamps |= d.lamp
        return payload(((d, self.occurrences[k]) for k, d in sorted(self.active.items())), lamps)

    def dm2(self) -> bytes:
        return payload(((d, self.occurrences[k]) for k, d in sorted(self.previous.items())), Lamp(0))

    def clear(self) -> None:
        """DM11: forget the previously active DTCs and every count; active ones stay, counted once."""
        self.previous.clear()
        self.occurrences = dict.fromkeys(self.active, 1)
