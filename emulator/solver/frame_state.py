"""The integrator's state as one typed record: tolerances, step-size controller, statistics, arrays.

One element of a numpy structured array, passed to the compiled code as a
single argument and read there by field name (``r.h``, ``r.jac``). The
arrays are fields of the record too (fixed sizes for the model's states);
Python sees them as views, so the integrator's ``y`` is the record's.
"""

from __future__ import annotations

import numpy as np

#: Rows of the work matrix ``wv`` (N_WORK x n): the stages, trial states and scratch of a step.
W_F0, W_K1, W_K2, W_K3, W_K4, W_K5, W_K6, W_YT, W_DY, W_YW, W_FW, W_DELTA, W_YNEW, W_PERM = range(14)
N_WORK = 14

#: The per-frame statistics (reset at the start of each frame), in FrameStats' order.
STATS = ("accepted", "rejected", "rhs_evals", "jac_evals", "forced", "dense_lu", "events")


def dtype(n: int) -> np.dtype:
    """The record for a model of ``n`` states."""
    return np.dtype(
        [
            # tolerances and limits (SolverSettings)
            ("rtol", "f8"),
            ("fd_step", "f8"),
            ("h_floor", "f8"),
            ("h_min", "f8"),
            ("h_event", "f8"),
            ("fd_jacobian", "i8"),
            ("max_steps", "i8"),
            ("n_pressures", "i8"),
            ("n_norm", "i8"),
            # the step-size controller, kept from frame to frame
            ("h", "f8"),  # step proposed for the next step [s]
            ("h_acc", "f8"),  # last accepted step [s]
            ("err_acc", "f8"),  # its error norm
            ("n_acc", "f8"),  # accepted steps so far
            # this frame's statistics
            *((name, "i8") for name in STATS),
            # arrays
            ("y", "f8", (n,)),
            ("atol", "f8", (n,)),
            ("typical", "f8", (n,)),
            ("jac", "f8", (n, n)),
            ("e_lu", "f8", (n, n)),
            ("piv", "i8", (n,)),
            ("wv", "f8", (N_WORK, n)),
        ]
    )


def new(n: int) -> np.ndarray:
    """A zeroed record (a structured array of one element)."""
    return np.zeros(1, dtype=dtype(n))
