"""The record of an offline run: the states, inputs and solver steps at every frame boundary.

The offline runner (:mod:`emulator.runner.offline`) makes it; the CSV writer and the plots
(:mod:`emulator.output`) read it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from emulator.model.parameters import ParameterSet
from emulator.solver.integrator import ACCEL_INPUT, STEER_INPUT


@dataclass
class Trace:
    """Rows at the frame boundaries t_n = n * frame_s, n = 0..N.

    ``y[n]`` is the state at t_n; ``yh_m[n]`` the plunger travel applied
    from t_n on (row N: the profile's value at t_N, applied to nothing).
    ``accepted[n]``, ``rejected[n]``: solver steps of frame n (t_n -> t_n+1).
    A chunk of :func:`stream` is a Trace of rows ``first_row`` on.
    """

    frame_s: float
    y: np.ndarray
    yh_m: np.ndarray
    accepted: np.ndarray
    rejected: np.ndarray
    coefficients: np.ndarray
    params: ParameterSet
    first_row: int = 0
    #: The frame's inputs held from each row on (:func:`valve_input_row`: the modulators', and the
    #: steer angle), for a run with them.
    valve_inputs: np.ndarray | None = None

    @property
    def t(self) -> np.ndarray:
        return (self.first_row + np.arange(len(self.y))) * self.frame_s

    @property
    def steer_rad(self) -> np.ndarray:
        """The road-wheel steer angle held from each row on [rad] (0 for a run without inputs)."""
        if self.valve_inputs is None:
            return np.zeros(len(self.y))
        return np.ascontiguousarray(self.valve_inputs[:, STEER_INPUT])

    @property
    def accel_pct(self) -> np.ndarray:
        """The accelerator held from each row on [%] (0 for a run without inputs)."""
        if self.valve_inputs is None:
            return np.zeros(len(self.y))
        return np.ascontiguousarray(self.valve_inputs[:, ACCEL_INPUT])
