"""Offline runner: the model through a whole input sequence in simulated time, as fast as it goes.

:func:`stream` yields the trace in chunks of rows, so that a long run needs no
more memory than one chunk (the CSV is written as it comes); :func:`simulate`
collects the chunks into one :class:`Trace`.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np

from emulator.bus import dbc
from emulator.model import states
from emulator.model.parameters import ParameterSet
from emulator.solver.integrator import SolverSettings, make_integrator

#: Frames per call into compiled code (a second of simulated time at 10 ms): a progress bar can follow.
CHUNK_FRAMES = 100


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

    @property
    def t(self) -> np.ndarray:
        return (self.first_row + np.arange(len(self.y))) * self.frame_s


def default_frame_s() -> float:
    """The DBC's frame [s]."""
    return dbc.frame_ms() / 1e3


def stream(
    params: ParameterSet,
    yh_rows: Callable[[int, int], np.ndarray],
    n_frames: int,
    *,
    frame_s: float | None = None,
    settings: SolverSettings | None = None,
    drained: tuple[str, ...] = (),
    coeffs: np.ndarray | None = None,
    chunk_frames: int = CHUNK_FRAMES,
) -> Iterator[Trace]:
    """Run ``n_frames`` frames; ``yh_rows(a, b)`` [m] gives the input of rows a..b-1 (held over each
    frame; ``frame_s`` defaults to the DBC's frame). Yields the rows 0..n_frames in order, in chunks
    of ``chunk_frames`` rows."""
    frame_s = default_frame_s() if frame_s is None else frame_s
    integrator = make_integrator(params, frame_s=frame_s, settings=settings, drained=drained, coeffs=coeffs)
    c = integrator.coefficients
    start = 0
    while start < n_frames:
        stop = min(start + chunk_frames, n_frames)
        yh = np.asarray(yh_rows(start, stop), dtype=np.float64)
        y = np.empty((stop - start, states.N_STATES))
        y[0] = integrator.y
        y_end, steps = integrator.advance_many(yh)
        y[1:] = y_end[:-1]
        yield Trace(frame_s, y, yh, steps[:, 0].copy(), steps[:, 1].copy(), c, params, start)
        start = stop
    last = np.asarray(yh_rows(n_frames, n_frames + 1), dtype=np.float64)
    zeros = np.zeros(1, dtype=np.int64)
    yield Trace(frame_s, integrator.y[None, :].copy(), last, zeros, zeros.copy(), c, params, n_frames)


def simulate(
    params: ParameterSet,
    yh_per_row: np.ndarray,
    *,
    frame_s: float | None = None,
    settings: SolverSettings | None = None,
    drained: tuple[str, ...] = (),
    coeffs: np.ndarray | None = None,
) -> Trace:
    """Run ``len(yh_per_row) - 1`` frames; ``yh_per_row[n]`` [m] is held over frame n."""
    yh = np.asarray(yh_per_row, dtype=np.float64)
    frame_s = default_frame_s() if frame_s is None else frame_s
    chunks = list(stream(params, lambda a, b: yh[a:b], len(yh) - 1, frame_s=frame_s, settings=settings,
                         drained=drained, coeffs=coeffs))  # fmt: skip
    first = chunks[0]
    return Trace(frame_s, np.concatenate([k.y for k in chunks]), yh,
                 np.concatenate([k.accepted for k in chunks]), np.concatenate([k.rejected for k in chunks]),
                 first.coefficients, params)  # fmt: skip
