"""Clients of the emulator that stand in for the software under test (never part of the plant)."""
