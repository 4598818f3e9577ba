"""The subcommands by name: the module that holds each (``emulator.cli.<module>``) and its one line.

Read by ``emulator --help`` without importing any subcommand (they import numba, python-can and
the model), and by each subcommand's own parser, so that the line is written once.
"""

from __future__ import annotations

#: name -> (module in emulator.cli, the line `emulator --help` shows)
COMMANDS: dict[str, tuple[str, str]] = {
    "simulate": ("simulate", "run the model offline over a pedal profile"),
    "run": ("run", "run the live ECU on a CAN bus"),
    "replay": ("replay", "replay an `emulator run --log` through the tick and compare every frame it sent"),
    "demo": ("demo", "the live ECU driven by a built-in tester (vcan0 if present, else an embedded bus)"),
    "demand": ("demand", "print BRAKE_DEMAND frames for cansend (counter 0-15, CRC set)"),
    "scenario": ("scenario", "run scenario files (demand, faults, expectations) and give verdicts"),
    "campaign": ("campaign", "run scenarios over a parameter matrix on all cores (or a Dask cluster)"),
    "faults": ("faults", "list the fault kinds, their parameters and codes"),
    "control": (
        "control",
        "print the EMULATOR_CONTROL frame that injects or clears a fault, or restarts the vehicle "
        "(cansend syntax)",
    ),
    "abs-reference": (
        "abs_reference",
        "the reference ABS as a bus client: WHEEL_SPEEDS in, VALVE_COMMANDS out",
    ),
    "fmu": ("fmu", "build the plant as an FMI 2.0 or 3.0 co-simulation FMU, for Simulink, FMPy, ..."),
}


def help_of(name: str) -> str:
    """The line of subcommand ``name`` in ``emulator --help``."""
    return COMMANDS[name][1]
