"""Pneumatic faults: they act on the coefficient vector (the parameters seam), never in the solver.

Each fault edits a copy of the healthy coefficients while it is active; the
integrator sees a changed model from the next frame on, as it sees a changed
pedal. The slots they use (leak orifices, fixed valve positions, a stuck
relay piston) are part of the model, zero or off when healthy: see
:mod:`emulator.model.coefficients`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emulator.model.coefficients import (
    KC,
    KV,
    LEAK0,
    RELAY_FREE,
    RELAY_STUCK_CLOSED,
    RELAY_STUCK_OPEN,
    K,
    chamber_slot,
    leak_psi,
    set_surface,
    vehicle_slot,
)
from emulator.model.states import PRESSURES, WHEEL_NAMES, S
from emulator.vehicle import parameters as vehicle_parameters

#: Long pipes and their last internal chamber (the far end); short pipes and the chamber they end in.
#: A long pipe's last internal chamber, where a rupture near its far end vents.
LONG_PIPE_OUTLETS: dict[int, S] = {5: S.pl13, 6: S.pl23, 8: S.pl43, 9: S.pl33}
SHORT_PIPES: dict[int, S] = {10: S.pk1, 14: S.pk2, 18: S.p1, 20: S.pk3, 21: S.pk4}
PIPE_PSI: dict[int, K] = {
    5: K.PSI5,
    6: K.PSI6,
    8: K.PSI8,
    9: K.PSI9,
    10: K.PSI10,
    14: K.PSI14,
    18: K.PSI18,
    20: K.PSI20,
    21: K.PSI21,
}
RESERVOIRS: dict[str, S] = {"z1": S.pz1, "z2": S.pz2, "z3": S.pz3}
PRESSURE_NAMES: tuple[str, ...] = tuple(s.name for s in PRESSURES)


@dataclass(frozen=True)
class Leak:
    """An orifice of ``diameter_mm`` from pressure state ``at`` to atmosphere."""

    at: str
    diameter_mm: float

    def apply(self, c: np.ndarray) -> None:
        i = LEAK0 + int(S[self.at])
        c[i] += leak_psi(c, self.diameter_mm * 1e-3)


@dataclass(frozen=True)
class PipeBlockage:
    """Pipe ``pipe``'s flow coefficient scaled by ``factor`` (0: blocked, 1: healthy)."""

    pipe: int
    factor: float

    def apply(self, c: np.ndarray) -> None:
        c[PIPE_PSI[self.pipe]] *= self.factor


@dataclass(frozen=True)
class CircuitRupture:
    """Pipe ``pipe`` broken near its far end: its last internal chamber (long pipes) or the
    chamber it feeds (short pipes) vents to atmosphere through ``diameter_mm``."""

    pipe: int
    diameter_mm: float

    def apply(self, c: np.ndarray) -> None:
        state = LONG_PIPE_OUTLETS.get(self.pipe) or SHORT_PIPES[self.pipe]
        c[LEAK0 + int(state)] += leak_psi(c, self.diameter_mm * 1e-3)


@dataclass(frozen=True)
class ReservoirDrained:
    """Reservoir ``reservoir`` (z1, z2, z3) emptied through its drain valve of ``diameter_mm``."""

    reservoir: str
    diameter_mm: float

    def apply(self, c: np.ndarray) -> None:
        c[LEAK0 + int(RESERVOIRS[self.reservoir])] += leak_psi(c, self.diameter_mm * 1e-3)


@dataclass(frozen=True)
class RelayStuck:
    """The relay piston stuck: ``closed`` (inlet and exhaust shut) or ``open`` (inlet fully open)."""

    position: str

    def apply(self, c: np.ndarray) -> None:
        c[K.RELAY_STUCK] = RELAY_STUCK_CLOSED if self.position == "closed" else RELAY_STUCK_OPEN


@dataclass(frozen=True)
class ValveSectionStuck:
    """Brake-valve section ``section`` (1, 2) stuck: ``released`` (y = 0: exhaust open), ``lap``
    (both channels shut) or ``applied`` (inlet fully open)."""

    section: int
    position: str

    def apply(self, c: np.ndarray) -> None:
        on, pos = (K.Y1_FIXED_ON, K.Y1_FIXED) if self.section == 1 else (K.Y2_FIXED_ON, K.Y2_FIXED)
        lap = c[K.CA1] if self.section == 1 else c[K.CA2]
        full = c[K.Q1] if self.section == 1 else c[K.Q2]
        c[on] = 1.0
        c[pos] = {"released": 0.0, "lap": lap, "applied": full}[self.position]


@dataclass(frozen=True)
class BrokenSpring:
    """The return spring of brake chamber ``chamber`` (1-4: FL, FR, RL, RR) broken: stiffness 0."""

    chamber: int

    def apply(self, c: np.ndarray) -> None:
        c[chamber_slot(self.chamber - 1, KC.C)] = 0.0


#: The solenoids of a modulator, in the order of their openings' slots, and their names as a fault
#: names them: ``<wheel>-<solenoid>`` (fl-backup ... rr-exhaust).
SOLENOIDS = ("backup", "inlet", "exhaust")
SOLENOID_NAMES = tuple(f"{w}-{v}" for w in WHEEL_NAMES for v in SOLENOIDS)
#: A road change names the surface, and the side when only one changes: ``ice``, ``ice@left``, ``ice@right``.
SIDES = ("both", "left", "right")


@dataclass(frozen=True)
class SolenoidStuck:
    """A modulator's solenoid (``fl-exhaust``) held at ``opening`` (1 open, 0 closed, or between),
    whatever its command."""

    solenoid: str
    opening: float

    def apply(self, c: np.ndarray) -> None:
        wheel, valve = self.solenoid.split("-")
        j, v = WHEEL_NAMES.index(wheel), SOLENOIDS.index(valve)
        c[vehicle_slot(KV.STUCK0, 3 * j + v)] = self.opening


@dataclass(frozen=True)
class RoadChange:
    """The road under one side (``ice@right``) or both (``ice``) becomes another surface (not a fault
    of the truck: a change of the world, injected the same way)."""

    road: str

    def apply(self, c: np.ndarray) -> None:
        name, _, only = self.road.partition("@")
        s = vehicle_parameters.surface(name)
        for j, side in enumerate(("left", "right", "left", "right")):
            if only in ("", side):
                set_surface(c, j, s)


def road_names(surfaces: tuple[str, ...]) -> tuple[str, ...]:
    """Every ``road`` a road change may name: each surface for both sides, or ``@left`` / ``@right``."""
    return tuple(f"{s}{'' if side == 'both' else '@' + side}" for s in surfaces for side in SIDES)


def healthy(c: np.ndarray) -> bool:
    """No pneumatic fault in ``c``."""
    return bool(np.all(c[LEAK0 : LEAK0 + len(PRESSURES)] == 0.0)) and c[K.RELAY_STUCK] == RELAY_FREE


@dataclass(frozen=True)
class CompressorFailure:
    """The compressor delivers no air (the reservoirs are no longer refilled)."""

    def apply(self, c: np.ndarray) -> None:
        c[vehicle_slot(KV.Q_PER_SPEED)] = 0.0


#: A stuck governor's states: the compressor always delivering, or never.
GOVERNOR_STATES = {"delivering": 1.0, "idling": 0.0}


@dataclass(frozen=True)
class GovernorStuck:
    """The governor stuck ``state``: ``delivering`` (the supply line climbs past its cut-out) or
    ``idling`` (the compressor never delivers)."""

    state: str

    def apply(self, c: np.ndarray) -> None:
        c[vehicle_slot(KV.GOV_STUCK)] = GOVERNOR_STATES[self.state]


@dataclass(frozen=True)
class EngineTorqueLoss:
    """The engine gives at most ``factor`` of its full-load torque (0: none)."""

    factor: float

    def apply(self, c: np.ndarray) -> None:
        c[vehicle_slot(KV.TORQUE_FACTOR)] *= self.factor
