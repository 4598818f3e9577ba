"""The model stage: the air brake and the vehicle integrated over one frame with the inputs held
(the plunger travel and each wheel's modulator commands or pressure setpoint)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emulator.bus.events import EventLog
from emulator.model.coefficients import KV, vehicle_slot
from emulator.model.units import KMH_PER_MPS
from emulator.pipeline.context import Frame
from emulator.solver.integrator import INPUTS_AT, N_INPUTS, Integrator, SolverError, write_inputs

#: Where the coefficients hold the front wheels' steer angle and the steering ratio.
STEER_SLOT = vehicle_slot(KV.STEER)
RATIO_SLOT = vehicle_slot(KV.STEER_RATIO)
#: ... and the accelerator, TSC1's override and the reference torque its percentages are of.
ACCEL_SLOT = vehicle_slot(KV.ACCEL)
TSC1_MODE_SLOT = vehicle_slot(KV.TSC1_MODE)
TSC1_TORQUE_SLOT = vehicle_slot(KV.TSC1_TORQUE)
T_REF_SLOT = vehicle_slot(KV.T_REF)


def set_valve_inputs(c: np.ndarray, valves: tuple[int, ...], setpoints_kpa: tuple[float | None, ...]) -> None:
    """Write one frame's modulator inputs into the coefficient vector ``c``, in place: per wheel the
    command bits, or (when given) the pressure setpoint [kPa gauge], which then rules that wheel."""
    write_inputs(c[INPUTS_AT : INPUTS_AT + N_INPUTS], valves, setpoints_kpa)


@dataclass
class ModelStage:
    integrator: Integrator
    log: EventLog
    solver_errors: int = 0

    def run(self, frame: Frame) -> None:
        if frame.restart_kmh is not None:
            self.integrator.restart_vehicle(frame.restart_kmh / KMH_PER_MPS)
        c = self.integrator.coefficients
        set_valve_inputs(c, frame.valves, frame.setpoints_kpa)
        c[STEER_SLOT] = frame.steering_wheel_rad / c[RATIO_SLOT]
        c[ACCEL_SLOT] = frame.accelerator_pct
        c[TSC1_MODE_SLOT] = frame.tsc1_mode
        c[TSC1_TORQUE_SLOT] = frame.tsc1_torque_pct / 100.0 * c[T_REF_SLOT]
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
