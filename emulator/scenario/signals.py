"""The signals expectations can name, at the three levels of a run.

- model: ``<state>_kpa`` (every pressure, gauge), ``x1_mm``..``x4_mm``,
  ``pedal_pct`` (the demand the ECU applied), ``active_faults``;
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
from emulator.model.states import PRESSURES, STROKES

MODEL: tuple[str, ...] = (
    *(f"{s.name}_kpa" for s in PRESSURES),
    *(f"{s.name}_mm" for s in STROKES),
    "pedal_pct",
    "active_faults",
)
SENSORS: tuple[str, ...] = tuple(f"sensor.{n}" for n in sensors.NAMES)

BUS: dict[str, tuple[str, ...]] = {
    m: tuple(s.name for s in dbc.message(dbc.default(), m).signals) for m in MESSAGES
}
STATUS_SIGNALS: tuple[str, ...] = tuple(s for m in STATUS_MESSAGES for s in BUS[m])
HELP = (
    "<state>_kpa, x1_mm..x4_mm, pedal_pct, active_faults, sensor.<name>, bus.<MESSAGE>.<Signal>, "
    "status.<Signal>"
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
