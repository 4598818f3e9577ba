"""The seams of the pipeline: what each stage reads from the frame context and what it writes.

The stages run in this order: receive -> model -> sensors -> status ->
transmit. A fault wraps a stage at its seam (:mod:`emulator.pipeline.seams`):
the wrapper has the same protocol, so the pipeline cannot tell them apart.
"""

from __future__ import annotations

from typing import Protocol

from emulator.pipeline.context import Frame


class Stage(Protocol):
    def run(self, frame: Frame) -> None: ...


class Receive(Stage, Protocol):
    """Reads ``rx``; writes ``pedal_pct`` and ``plunger_m`` (the demand decoded, with its policy)."""


class Model(Stage, Protocol):
    """Reads ``plunger_m``; advances the model one frame and moves ``n``, ``t_s`` on."""

    def set_coefficients(self, c) -> None: ...


class Sensors(Stage, Protocol):
    """Writes ``readings`` (``indications``, ``active_faults``, ``dtcs`` stay empty when healthy)."""


class Status(Stage, Protocol):
    """Writes ``status``: the values of the emulator's status messages."""


class Transmit(Stage, Protocol):
    """Reads ``readings``, ``indications``, ``dtcs``, ``status``; writes ``out``."""
