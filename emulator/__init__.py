"""Virtual air-brake ECU / valve emulator on CAN."""

__version__ = "0.1.0"
