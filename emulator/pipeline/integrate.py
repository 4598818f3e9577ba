"""The model stage: the air brake integrated over one frame with the demand held."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emulator.pipeline.context import Frame
from emulator.pipeline.events import EventLog
from emulator.solver.integrator import Integrator, SolverError


@dataclass
class ModelStage:
    integrator: Integrator
    log: EventLog
    solver_errors: int = 0

    def run(self, frame: Frame) -> None:
        try:
            self.integrator.advance(frame.plunger_m)
        except SolverError as exc:  # keep the loop and simulated time going; the state stays where it got
            self.solver_errors += 1
            self.integrator.skip_frame()
            self.log.append(str(exc))
        frame.n, frame.t_s = self.integrator.frame_index, self.integrator.t

    def set_coefficients(self, c: np.ndarray) -> None:
        """The model from this frame on (the parameters seam: pneumatic faults)."""
        self.integrator.coefficients[:] = c
