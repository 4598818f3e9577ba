"""The signals expectations can name, at the three levels of a run.

- model: the columns of ``simulate``'s CSV (:func:`emulator.output.csv_trace.columns`):
  ``<state>_kpa`` (every pressure, gauge), ``x1_mm``..``x4_mm``, the valve pistons
  ``y1_mm``, ``y2_mm``, ``yr_mm``, the plunger ``yh_mm``, ``pedal_pct`` (the demand the
  ECU applied); with the vehicle ``v_kmh``, ``x_m``, ``ax_mps2`` and per wheel
  ``w_<w>_kmh``, ``slip_<w>``, ``mu_<w>``, ``tb_<w>_knm``, ``valves_<w>``; and ``active_faults``;
- sensor: ``sensor.<name>`` (``sensor.pk4``: what the rear-right pressure
  sensor reads, after sensor faults; NaN while it sends an indication);
- bus: ``bus.<MESSAGE>.<Signal>`` (the last value on the bus, after bus
  faults; NaN before the first frame), and ``status.<Signal>`` for the
  signals of EMULATOR_STATUS, EMULATOR_REJECTS and EMULATOR_E2E.
"""

from __future__ import annotations

from emulator.bus import dbc, sensors
from emulator.bus.transmit import STATUS_MESSAGES
from emulator.faults.catalogue import MESSAGES
from emulator.output import csv_trace

MODEL: tuple[str, ...] = (*csv_trace.columns(vehicle=True, pedal=True)[1:], "active_faults")
#: The model signals of a run with the vehicle only (speed, distance, per wheel slip, ...).
VEHICLE: tuple[str, ...] = csv_trace.VEHICLE_COLUMNS
SENSORS: tuple[str, ...] = tuple(f"sensor.{n}" for n in sensors.NAMES)

BUS: dict[str, tuple[str, ...]] = {
    m: tuple(s.name for s in dbc.message(dbc.default(), m).signals) for m in MESSAGES
}
STATUS_SIGNALS: tuple[str, ...] = tuple(s for m in STATUS_MESSAGES for s in BUS[m])
HELP = (
    "<state>_kpa, x1_mm..x4_mm, y1_mm, y2_mm, yr_mm, yh_mm, pedal_pct, active_faults; with the "
    "vehicle v_kmh, x_m, ax_mps2, w_<wheel>_kmh, slip_<wheel>, mu_<wheel>, tb_<wheel>_knm, "
    "valves_<wheel>; sensor.<name>, bus.<MESSAGE>.<Signal>, status.<Signal>"
)


def known(name: str) -> bool:
    if name in MODEL or name in SENSORS:
        return True
    if name.startswith("status."):
        return name.removeprefix("status.") in STATUS_SIGNALS
    if name.startswith("bus."):
        msg, _, sig = name.removeprefix("bus.").partition(".")
        return msg in BUS and sig in BUS[msg]
    return False


def unit(name: str) -> str:
    """The DBC unit of a ``bus.`` or ``status.`` signal."""
    msg, sig = bus_of(name)
    return dbc.message(dbc.default(), msg).get_signal_by_name(sig).unit or ""


def bus_of(name: str) -> tuple[str, str]:
    """(message, signal) of a ``bus.`` or ``status.`` signal."""
    if name.startswith("status."):
        sig = name.removeprefix("status.")
        msg = next(m for m in STATUS_MESSAGES if sig in BUS[m])
        return msg, sig
    msg, _, sig = name.removeprefix("bus.").partition(".")
    return msg, sig
