"""The model stage: the air brake and the vehicle integrated over one frame with the inputs held
(the plunger travel and each wheel's modulator commands or pressure setpoint)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emulator.model.coefficients import KV, vehicle_slot
from emulator.pipeline.context import Frame
from emulator.pipeline.events import EventLog
from emulator.solver.integrator import Integrator, SolverError

CMD0, MODE0, PSET0 = vehicle_slot(KV.CMD0), vehicle_slot(KV.MODE0), vehicle_slot(KV.PSET0)


def set_valve_inputs(c: np.ndarray, valves: tuple[int, ...], setpoints_kpa: tuple[float | None, ...]) -> None:
    """Write one frame's modulator inputs into the coefficient vector ``c``, in place: per wheel the
    command bits, or (when given) the pressure setpoint [kPa gauge], which then rules that wheel."""
    for j in range(4):
        sp = setpoints_kpa[j]
        c[CMD0 + j] = valves[j]
        c[MODE0 + j] = 0.0 if sp is None else 1.0
        c[PSET0 + j] = 0.0 if sp is None else sp * 1e3


@dataclass
class ModelStage:
    integrator: Integrator
    log: EventLog
    solver_errors: int = 0

    def run(self, frame: Frame) -> None:
        set_valve_inputs(self.integrator.coefficients, frame.valves, frame.setpoints_kpa)
        try:
            self.integrator.advance(frame.plunger_m)
        except SolverError as exc:  # keep the loop and simulated time going; the state stays where it got
            self.solver_errors += 1
            self.integrator.skip_frame()
            self.log.append(str(exc))
        frame.n, frame.t_s = self.integrator.frame_index, self.integrator.t

    def set_coefficients(self, c: np.ndarray) -> None:
        """The model from this frame on (the parameters seam: pneumatic faults). The frame's
        modulator inputs are the model stage's own: they are written again at each run."""
        self.integrator.coefficients[:] = c
