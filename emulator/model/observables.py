"""Quantities a user wants to see, by name, computed from a state and the input.

Pressures leave the model absolute [Pa]; here they become gauge [kPa]
(p - p_a), strokes and displacements [mm], exhaust flows [g/s].
"""

from __future__ import annotations

import numpy as np

from emulator.kernel import kernel
from emulator.model import brake_valve, chambers, relay_valve
from emulator.model.coefficients import GEARS, KV, VEHICLE0, K
from emulator.model.rhs import valve_flows
from emulator.model.states import CHAMBERS, PRESSURES, STROKES, S

#: Exhaust channels to atmosphere: brake-valve sections 1 and 2, relay valve.
EXHAUSTS = ("o1", "o2", "oi")


def gauge_kpa(y: np.ndarray, c: np.ndarray) -> dict[str, float]:
    """Every pressure state as gauge kPa, keyed ``<state>_kpa``."""
    pa = c[K.PA]
    return {f"{s.name}_kpa": (y[s] - pa) / 1e3 for s in PRESSURES}


def valve_displacements_mm(y: np.ndarray, yh_m: float, c: np.ndarray) -> dict[str, float]:
    """Brake-valve pistons y1, y2 and relay piston yr [mm]."""
    y1, y2 = brake_valve.displacements(yh_m, y[S.p11], y[S.p12], y[S.p13], y[S.p21], y[S.p22], c)
    yr = relay_valve.displacement(y[S.p4], y[S.p2], c)
    return {"y1_mm": y1 * 1e3, "y2_mm": y2 * 1e3, "yr_mm": yr * 1e3}


@kernel
def valve_displacements_rows(y: np.ndarray, yh_m: np.ndarray, c: np.ndarray) -> np.ndarray:
    """y1, y2, yr [m] of every row of states ``y`` (rows, 36) with inputs ``yh_m`` [m] (rows,)."""
    out = np.empty((y.shape[0], 3))
    for n in range(y.shape[0]):
        r = y[n]
        out[n, 0], out[n, 1] = brake_valve.displacements(
            yh_m[n], r[S.p11], r[S.p12], r[S.p13], r[S.p21], r[S.p22], c
        )
        out[n, 2] = relay_valve.displacement(r[S.p4], r[S.p2], c)
    return out


def exhaust_flows_g_s(y: np.ndarray, yh_m: float, c: np.ndarray, r_gas_t: float) -> dict[str, float]:
    """Mass flows out of the three exhausts [g/s]; ``r_gas_t`` = R T [J/kg]."""
    _, q_o1, _, q_o2, _, q_oi = valve_flows(y, yh_m, c)
    return {f"q_{name}_g_s": q * 1e3 / r_gas_t for name, q in zip(EXHAUSTS, (q_o1, q_o2, q_oi), strict=True)}


def volumes(y: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Volume [m^3] of each of the 28 pressure chambers (brake chambers at their stroke)."""
    vol = np.empty(len(PRESSURES))
    fixed = {
        S.pz1: K.VZ1,
        S.pz2: K.VZ2,
        S.pz3: K.VZ3,
        S.p11: K.V11,
        S.p12: K.V12,
        S.p13: K.V13,
        S.p21: K.V21,
        S.p22: K.V22,
        S.pw: K.VW,
        S.p1: K.VR1,
        S.p2: K.VR2,
        S.p4: K.VR4,
    }
    for s, k in fixed.items():
        vol[s] = c[k]
    for pipe, states in (
        (K.VL5, (S.pl11, S.pl12, S.pl13)),
        (K.VL6, (S.pl21, S.pl22, S.pl23)),
        (K.VL9, (S.pl31, S.pl32, S.pl33)),
        (K.VL8, (S.pl41, S.pl42, S.pl43)),
    ):
        for s in states:
            vol[s] = c[pipe]
    for j, (k, x) in enumerate(zip(CHAMBERS, STROKES, strict=True)):
        vol[k] = chambers.volume(y[x], c, j)
    return vol


def air_mass_kg(y: np.ndarray, c: np.ndarray, r_gas_t: float) -> float:
    """Total air mass sum p V / (R T) [kg] over all chambers (docs/model.md, Checks)."""
    return float(np.dot(y[: len(PRESSURES)], volumes(y, c)) / r_gas_t)


def side_slip(y: np.ndarray) -> np.ndarray:
    """The side slip angle beta = atan2(v_y, v_x) [rad] of rows of states ``y`` (docs/model.md, The
    vehicle in the plane); 0 where the truck stands."""
    vx, vy = y[..., S.vx], y[..., S.vy]
    return np.where((vx == 0.0) & (vy == 0.0), 0.0, np.arctan2(vy, vx))


def roll_angle(y: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The body's roll angle phi = g_phi a_yf [rad] of rows of states ``y``, [P-7] (positive: rolled
    to the right, outward in a left turn). Truth only: nothing in the model depends on it."""
    return c[VEHICLE0 + KV.ROLL_GAIN] * y[..., S.ayf]


def _total_ratio(y: np.ndarray, c: np.ndarray) -> np.ndarray:
    """i_g i_a [1] of rows of states ``y`` (0 with the engine off), as :mod:`emulator.model.drive`."""
    gear = y[..., S.gear].astype(int)
    ratios = np.concatenate([[0.0], c[VEHICLE0 + KV.GEAR_RATIO0 : VEHICLE0 + KV.GEAR_RATIO0 + GEARS]])
    return ratios[np.clip(gear, 0, GEARS)] * c[VEHICLE0 + KV.I_AXLE]


def engine_speed(y: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The engine's speed n_e [rad/s] of rows of states ``y``, (D3): i_g i_a times the rear wheels'
    mean with the clutch closed and no shift under way, the held speed otherwise; 0 off."""
    engaged = (y[..., S.clutch] == 2.0) & (y[..., S.shift] == 0.0)
    axle = 0.5 * (y[..., S.w3] + y[..., S.w4])
    return np.where(engaged, _total_ratio(y, c) * axle, y[..., S.ne_free])


def drive_torque(y: np.ndarray, c: np.ndarray) -> np.ndarray:
    """The drive torque at each rear wheel T_d = eta i_g i_a T_e / 2 [N m] of rows of states ``y``,
    (D4): 0 with the clutch open or a shift under way."""
    passes = (y[..., S.clutch] != 0.0) & (y[..., S.shift] == 0.0)
    return np.where(passes, 0.5 * c[VEHICLE0 + KV.ETA] * _total_ratio(y, c) * y[..., S.te], 0.0)
