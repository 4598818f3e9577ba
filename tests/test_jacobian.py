"""The declared sparsity covers every dependency, and the colored Jacobian matches a plain one."""

from __future__ import annotations

import numpy as np

from emulator.model import coefficients, states
from emulator.model.rhs import rhs
from emulator.model.states import N_PRESSURES, N_STATES
from emulator.pipeline.integrate import set_valve_inputs
from emulator.solver.integrator import SolverSettings
from emulator.solver.jacobian import Structure, fd_jacobian
from emulator.vehicle.setup import VehicleSetup


def _random_states(c, rng, n):
    """Random states, and random modulator inputs written into ``c`` (bits, setpoints)."""
    pa = c[coefficients.K.PA]
    for _ in range(n):
        y = np.empty(N_STATES)
        y[:N_PRESSURES] = rng.uniform(pa, pa + 8e5, N_PRESSURES)
        y[list(states.STROKES)] = rng.uniform(-1e-5, 0.0201, 4)
        y[list(states.VELOCITIES)] = rng.uniform(-0.5, 0.5, 4)
        y[list(states.WHEELS)] = rng.uniform(0.0, 60.0, 4)
        y[states.S.vx] = rng.uniform(0.0, 30.0)
        y[states.S.dist] = rng.uniform(0.0, 100.0)
        y[states.S.af] = rng.uniform(-2.0, 8.0)
        y[list(states.VALVES)] = rng.uniform(0.0, 1.0, 12)
        mode = rng.integers(0, 2, 4)
        set_valve_inputs(
            c, tuple(rng.integers(0, 8, 4)), tuple(float(rng.uniform(0, 800)) if m else None for m in mode)
        )
        yield y, rng.uniform(0.0, 0.02)


def _column_jacobian(y, yh, c):
    f0 = np.zeros(N_STATES)
    rhs(y, yh, c, f0)
    jac = np.zeros((N_STATES, N_STATES))
    f1 = np.zeros(N_STATES)
    for j in range(N_STATES):
        yp = y.copy()
        yp[j] += 1e-7 * max(abs(y[j]), 1e-3)
        rhs(yp, yh, c, f1)
        jac[:, j] = (f1 - f0) / (yp[j] - y[j])
    return jac, f0


def test_every_dependency_is_in_the_pattern(params):
    c = VehicleSetup().coefficients(params)
    structure = Structure()
    rng = np.random.default_rng(7)
    for y, yh in _random_states(c, rng, 300):
        jac, _ = _column_jacobian(y, yh, c)
        outside = (jac != 0.0) & ~structure.pattern
        assert not outside.any(), [
            (states.S(i).name, states.S(j).name) for i, j in zip(*np.nonzero(outside), strict=True)
        ]


def test_colors_share_no_row_and_are_few():
    structure = Structure()
    p = structure.pattern
    for g in range(structure.n_colors):
        cols = structure.group_cols[structure.group_ptr[g] : structure.group_ptr[g + 1]]
        assert p[:, cols].sum(axis=1).max() <= 1
    # Every column of a row needs its own color, so the densest row bounds them from below: the
    # vehicle in the plane, whose nine states (four wheels, v_x, v_y, r and both lags) every tyre
    # force depends on. The greedy coloring needs at most two more.
    densest = int(p.sum(axis=1).max())
    assert densest <= structure.n_colors <= densest + 2


def test_colored_jacobian_matches_column_by_column(params):
    c = VehicleSetup().coefficients(params)
    s = SolverSettings()
    st = Structure()
    typical = s.atol() * s.typical_over_atol
    rng = np.random.default_rng(11)
    work = np.zeros((3, N_STATES))
    for y, yh in _random_states(c, rng, 20):
        ref, f0 = _column_jacobian(y, yh, c)
        jac = np.zeros((N_STATES, N_STATES))
        fd_jacobian(
            y,
            yh,
            c,
            f0,
            st.group_ptr,
            st.group_cols,
            st.col_ptr,
            st.row_idx,
            typical,
            s.fd_rel_step,
            jac,
            work[0],
            work[1],
            work[2],
        )
        scale = np.abs(ref).max(axis=1, keepdims=True) + 1e-300
        assert np.max(np.abs(jac - ref) / scale) < 1e-3
