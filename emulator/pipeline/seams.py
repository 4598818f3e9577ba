"""Faults at the pipeline's seams: each wraps one stage and has the stage's own protocol.

A healthy run installs none of them; a run with faults (a scenario's, or
EMULATOR_CONTROL's at run time) installs all four once, and each asks the
fault set what is active at the frame's time:

- receive: frames received, before they are decoded (lost or delayed demand);
- model: the coefficients (pneumatic faults), changed from this frame on;
- sensors: the readings (sensor faults), the active-fault count and the DTCs;
- transmit: the frames to send (bus faults).
"""

from __future__ import annotations

from dataclasses import dataclass

from emulator.faults import dtc
from emulator.faults.injector import FaultSet
from emulator.pipeline.context import Frame
from emulator.pipeline.stage import Model, Receive, Sensors, Stage, Transmit


@dataclass
class FaultedReceive:
    inner: Receive
    faults: FaultSet

    def run(self, frame: Frame) -> None:
        frame.rx = self.faults.incoming(list(frame.rx), frame.n, frame.t_s)
        self.inner.run(frame)


@dataclass
class FaultedModel:
    inner: Model
    faults: FaultSet

    def run(self, frame: Frame) -> None:
        c = self.faults.coefficients(frame.t_s)
        if c is not None:  # the active pneumatic faults changed
            self.inner.set_coefficients(c)
        self.inner.run(frame)

    def set_coefficients(self, c) -> None:
        self.inner.set_coefficients(c)


@dataclass
class FaultedSensors:
    inner: Sensors
    faults: FaultSet

    def run(self, frame: Frame) -> None:
        self.inner.run(frame)
        t = frame.t_s
        frame.readings, frame.indications = self.faults.sensors(frame.readings, t)
        active = self.faults.active(t)
        frame.active_faults = len(active)
        frame.dtcs = tuple(d for d in (dtc.of(f) for f in active) if d is not None)


@dataclass
class FaultedTransmit:
    inner: Transmit
    faults: FaultSet

    def run(self, frame: Frame) -> None:
        self.inner.run(frame)
        frame.out = self.faults.outgoing(frame.out, frame.n, frame.t_s)


#: The wrapper of each stage, in the stages' order (receive, model, sensors, status, transmit:
#: :mod:`emulator.pipeline.stage`); the status has no seam.
WRAPPERS = (FaultedReceive, FaultedModel, FaultedSensors, None, FaultedTransmit)


def wrapped(stages: list[Stage], faults: FaultSet) -> list[Stage]:
    """``stages`` (in that order), each wrapped at its seam."""
    return [s if w is None else w(s, faults) for s, w in zip(stages, WRAPPERS, strict=True)]
