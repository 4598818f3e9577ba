"""The low-air warning an EBS raises in DM1, from its reservoir pressure sensors (docs/bus.md, DM1).

FMVSS 121 S5.1.5 asks for a warning signal while the air pressure in a service reservoir is below
60 psi (414 kPa); the EBS reports it as J1939-73 DTCs on the circuits' own SPNs, FMI 1 (data valid
but below the normal operating range, most severe), with the red stop lamp: SPN 1087 (service brake
circuit 1 air pressure: Z1), 1088 (circuit 2: Z2) and 46 (pneumatic supply pressure: Z3, as AIR1
carries them). It reads the sensors as sent, so a faulty sensor raises or hides it, as on a truck.
"""

from __future__ import annotations

from emulator.bus.j1939.diagnostics import Dtc, Lamp
from emulator.bus.sensors import Readings
from emulator.model.units import PSI_PA

#: FMVSS 121 S5.1.5's low-pressure warning [kPa gauge].
LOW_KPA = 60.0 * PSI_PA / 1e3
#: The reservoirs' sensors and their SPNs.
RESERVOIR_SPNS = {"pz1": 1087, "pz2": 1088, "pz3": 46}
#: J1939-73's FMI 1: below normal, most severe.
FMI_LOW = 1


def low_air(readings: Readings) -> tuple[Dtc, ...]:
    """The DTCs of the reservoirs whose sensor reads below :data:`LOW_KPA`."""
    return tuple(
        Dtc(spn, FMI_LOW, Lamp.RED_STOP)
        for name, spn in RESERVOIR_SPNS.items()
        if name in readings and readings[name] < LOW_KPA
    )


def merged(faults: tuple[Dtc, ...], warnings: tuple[Dtc, ...]) -> tuple[Dtc, ...]:
    """The faults' DTCs, then the warnings not already among them (one DTC per SPN and FMI)."""
    seen = {d.key for d in faults}
    return (*faults, *(d for d in warnings if d.key not in seen))
