"""The CSV of a trace: one row per frame boundary, gauge kPa and mm, written as the rows come.

The columns are computed whole (numpy) and formatted a chunk of rows at a
time in compiled code (:mod:`emulator.output.fixed_point`, the same text as
``%.6f``): writing a trace costs less than integrating it. The file appears
complete or not at all.
"""

from __future__ import annotations

from pathlib import Path
from types import TracebackType
from typing import IO

import numpy as np

from emulator.inputs.profile import PEDAL_FULL_PCT
from emulator.model.coefficients import KV, K, vehicle_slot
from emulator.model.observables import (
    drive_torque,
    engine_speed,
    roll_angle,
    side_slip,
    valve_displacements_rows,
)
from emulator.model.states import PRESSURES, STROKES, WHEEL_NAMES, S
from emulator.model.units import KMH_PER_MPS, RPM_PER_RAD_S
from emulator.model.wheels import (
    TRUTH_ALPHA,
    TRUTH_AX,
    TRUTH_AY,
    TRUTH_FY,
    TRUTH_FZ,
    TRUTH_MU,
    TRUTH_SLIP,
    TRUTH_TB,
    truth_rows,
)
from emulator.output import fixed_point
from emulator.output.files import atomic_write
from emulator.output.trace import Trace
from emulator.vehicle import stops

#: Digits after the point of every column but time.
DECIMALS = fixed_point.DECIMALS
#: Rows end as RFC 4180 (and Python's csv module) say.
LINE_END = "\r\n"


def columns(vehicle: bool = False, pedal: bool = False) -> list[str]:
    """``t_s``, every pressure state ``<state>_kpa`` (gauge), ``x1_mm``..``x4_mm``, valve pistons, input
    (``yh_mm``, and with ``pedal`` the pedal ``pedal_pct`` beside it); with the ``vehicle``: its speed,
    distance and acceleration, then per wheel (fl, fr, rl, rr) its speed, slip, friction, brake torque
    and the modulator's command bits (1 B, 2 I, 4 E). Scenario CSVs and expectations take the same
    names (:mod:`emulator.scenario.signals`)."""
    out = [
        "t_s",
        *(f"{s.name}_kpa" for s in PRESSURES),
        *(f"{s.name}_mm" for s in STROKES),
        "y1_mm",
        "y2_mm",
        "yh_mm",
        *(["pedal_pct"] if pedal else []),
        "yr_mm",
    ]
    return out + (list(VEHICLE_COLUMNS) if vehicle else [])


#: The vehicle's columns: its speed (signed: negative rolling back), path length, signed travel and
#: acceleration, per wheel its speed, slip,
#: friction and brake torque [kN m]; the vehicle in the plane (lateral velocity, yaw rate, heading,
#: position, lateral acceleration, side slip, roll, steering-wheel angle); the drive (accelerator,
#: the engine's torque and speed, the gear, the drive torque at each rear wheel) and the air supply
#: (the supply line's pressure, gauge; 1 while the compressor delivers); per wheel its slip
#: angle, lateral force, normal load [kN] and lift (1: off the ground); last the modulators'
#: command bits.
VEHICLE_COLUMNS: tuple[str, ...] = (
    "v_kmh",
    "x_m",
    "s_m",
    "ax_mps2",
    *(quantity.format(w) for quantity in ("w_{}_kmh", "slip_{}", "mu_{}", "tb_{}_knm") for w in WHEEL_NAMES),
    "vy_mps",
    "r_degps",
    "psi_deg",
    "X_m",
    "Y_m",
    "ay_mps2",
    "beta_deg",
    "roll_deg",
    "delta_sw_deg",
    "accel_pct",
    "te_nm",
    "ne_rpm",
    "gear",
    "td_rl_nm",
    "td_rr_nm",
    "psup_kpa",
    "compressor_on",
    *(
        quantity.format(w)
        for quantity in ("alpha_{}_deg", "fy_{}_kn", "fz_{}_kn", "lift_{}", "valves_{}")
        for w in WHEEL_NAMES
    ),
)


def vehicle_table(
    y: np.ndarray,
    truth: np.ndarray,
    bits: np.ndarray,
    c: np.ndarray,
    steer_rad: np.ndarray | None = None,
    accel_pct: np.ndarray | None = None,
) -> list[np.ndarray]:
    """The :data:`VEHICLE_COLUMNS` of rows of states ``y``, their :func:`truth_rows` ``truth``, the
    modulators' command ``bits`` (rows x 4), the road-wheel steer angle ``steer_rad`` [rad] and the
    accelerator ``accel_pct`` [%] (None: straight, released), with the coefficients ``c`` (the wheels'
    radius, the steering ratio, the roll gain, the driveline)."""
    deg = np.degrees
    steer = np.zeros(len(y)) if steer_rad is None else steer_rad
    td = drive_torque(y, c)
    fz = truth[:, TRUTH_FZ : TRUTH_FZ + 4]
    return [
        stops.speeds_mps(y) * KMH_PER_MPS,
        y[:, S.dist],
        y[:, S.s],
        truth[:, TRUTH_AX],
        stops.wheel_speeds_kmh(y, c),
        truth[:, TRUTH_SLIP : TRUTH_SLIP + 4],
        truth[:, TRUTH_MU : TRUTH_MU + 4],
        truth[:, TRUTH_TB : TRUTH_TB + 4] / 1e3,
        y[:, S.vy],
        deg(y[:, S.r]),
        deg(y[:, S.psi]),
        y[:, S.X],
        y[:, S.Y],
        truth[:, TRUTH_AY],
        deg(side_slip(y)),
        deg(roll_angle(y, c)),
        deg(steer * c[vehicle_slot(KV.STEER_RATIO)]),
        np.zeros(len(y)) if accel_pct is None else accel_pct,
        y[:, S.te],
        engine_speed(y, c) * RPM_PER_RAD_S,
        y[:, S.gear],
        td,
        td,
        (y[:, S.p_sup] - c[K.PA]) / 1e3,
        ((y[:, S.governor] != 0.0) & (y[:, S.gear] >= 1.0)).astype(float),
        deg(truth[:, TRUTH_ALPHA : TRUTH_ALPHA + 4]),
        truth[:, TRUTH_FY : TRUTH_FY + 4] / 1e3,
        fz / 1e3,
        (fz == 0.0).astype(float),
        bits,
    ]


def table(
    trace: Trace, vehicle: bool = False, yh_full_m: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The times and the other columns of ``trace``'s rows, in the units of :func:`columns` (the pedal
    with ``yh_full_m``, the plunger travel of 100 % [m])."""
    c = trace.coefficients
    y = trace.y
    valves = valve_displacements_rows(y, trace.yh_m, c) * 1e3  # y1, y2, yr [mm]
    parts = [
        (y[:, [int(s) for s in PRESSURES]] - c[K.PA]) / 1e3,
        y[:, [int(s) for s in STROKES]] * 1e3,
        valves[:, 0],
        valves[:, 1],
        trace.yh_m * 1e3,
        *([trace.yh_m * (PEDAL_FULL_PCT / yh_full_m)] if yh_full_m is not None else []),
        valves[:, 2],
    ]
    if vehicle:
        truth = truth_rows(np.ascontiguousarray(y), c, trace.steer_rad)
        bits = np.zeros((len(y), 4)) if trace.valve_inputs is None else trace.valve_inputs[:, :4]
        parts += vehicle_table(
            y, truth, bits, c, trace.steer_rad, trace.accel_pct
        )  # the bits last: written as integers
    return np.round(trace.t, 9), np.column_stack(parts)


class CsvTrace:
    """``with CsvTrace(path) as csv: csv.write(chunk)`` for each chunk of a trace, in order."""

    def __init__(self, path: str | Path, vehicle: bool = False, yh_full_m: float | None = None) -> None:
        self.path = Path(path)
        self.vehicle = vehicle
        #: The plunger travel of 100 % pedal [m]: with it, ``pedal_pct`` beside ``yh_mm``.
        self.yh_full_m = yh_full_m
        self.rows = 0
        self._ctx = atomic_write(self.path, newline="")
        self._f: IO | None = None

    def __enter__(self) -> CsvTrace:
        self._f = self._ctx.__enter__()
        self._f.write(",".join(columns(self.vehicle, self.yh_full_m is not None)) + LINE_END)
        return self

    def write(self, trace: Trace) -> None:
        t, values = table(trace, self.vehicle, self.yh_full_m)
        times = [f"{x:g}" for x in t.tolist()]
        if self.vehicle:  # the command bits as integers, after the fixed-point columns
            text = fixed_point.text(times, values[:, :-4], ",", LINE_END)
            bits = values[:, -4:].astype(int).tolist()
            lines = text.split(LINE_END)[:-1]
            text = "".join(
                f"{line},{b[0]},{b[1]},{b[2]},{b[3]}{LINE_END}" for line, b in zip(lines, bits, strict=True)
            )
            self._f.write(text)
        else:
            self._f.write(fixed_point.text(times, values, ",", LINE_END))
        self.rows += len(times)

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self._ctx.__exit__(kind, exc, tb)


def write(trace: Trace, path: str | Path) -> None:
    """Write a whole trace as CSV."""
    with CsvTrace(path) as out:
        out.write(trace)
