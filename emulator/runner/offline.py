"""Offline runner: the model through a whole input sequence in simulated time, as fast as it goes."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from emulator.model import states
from emulator.model.parameters import ParameterSet
from emulator.solver.integrator import SolverSettings, make_integrator

FRAME_S = 0.01


@dataclass
class Trace:
    """Rows at the frame boundaries t_n = n * frame_s, n = 0..N.

    ``y[n]`` is the state at t_n; ``yh_m[n]`` the plunger travel applied
    from t_n on (row N: the profile's value at t_N, applied to nothing).
    ``accepted[n]``, ``rejected[n]``: solver steps of frame n (t_n -> t_n+1).
    """

    frame_s: float
    y: np.ndarray
    yh_m: np.ndarray
    accepted: np.ndarray
    rejected: np.ndarray
    coefficients: np.ndarray
    params: ParameterSet

    @property
    def t(self) -> np.ndarray:
        return np.arange(len(self.y)) * self.frame_s


#: Frames per call into compiled code in :func:`simulate` (a second of simulated time at 10 ms).
CHUNK_FRAMES = 100


def simulate(
    params: ParameterSet,
    yh_per_row: np.ndarray,
    *,
    frame_s: float = FRAME_S,
    settings: SolverSettings | None = None,
    drained: tuple[str, ...] = (),
    coeffs: np.ndarray | None = None,
    on_frame: Callable[[int], None] | None = None,
) -> Trace:
    """Run ``len(yh_per_row) - 1`` frames; ``yh_per_row[n]`` [m] is held over frame n."""
    integrator = make_integrator(params, frame_s=frame_s, settings=settings, drained=drained, coeffs=coeffs)
    n_rows = len(yh_per_row)
    y = np.empty((n_rows, states.N_STATES))
    accepted = np.zeros(n_rows, dtype=np.int64)
    rejected = np.zeros(n_rows, dtype=np.int64)
    y[0] = integrator.y
    frames = np.asarray(yh_per_row[:-1], dtype=np.float64)
    for start in range(0, len(frames), CHUNK_FRAMES):  # chunks: a progress bar can follow
        chunk = frames[start : start + CHUNK_FRAMES]
        y_chunk, steps = integrator.advance_many(chunk)
        y[start + 1 : start + 1 + len(chunk)] = y_chunk
        accepted[start : start + len(chunk)], rejected[start : start + len(chunk)] = steps[:, 0], steps[:, 1]
        if on_frame is not None:
            for n in range(start, start + len(chunk)):
                on_frame(n)
    return Trace(frame_s, y, np.asarray(yh_per_row, dtype=float), accepted, rejected,
                 integrator.coefficients, params)  # fmt: skip
