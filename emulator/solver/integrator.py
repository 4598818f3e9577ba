"""The frame integrator: the model's state and step size, advanced one frame at a time.

An :class:`Integrator` owns the state vector, the step-size controller and
all work arrays (allocated once), so that :meth:`Integrator.advance` does no
allocation and no Python work beyond one call into compiled code. Sample
times are ``frame_index * frame_s`` from an integer count, never summed floats.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import numpy as np

from emulator.model import coefficients, states
from emulator.model.parameters import ParameterSet
from emulator.model.states import (
    HELD,
    N_BRAKE_STATES,
    N_PRESSURES,
    N_STATES,
    STROKES,
    VALVES,
    VELOCITIES,
    WHEELS,
    S,
)
from emulator.model.wheels import vehicle_at
from emulator.solver import frame_state, lu_codegen, lu_unrolled, packed, rodas
from emulator.solver.jacobian import Structure
from emulator.vehicle.setup import VehicleSetup

JACOBIANS = ("analytic", "finite-differences")
#: A frame's inputs in the coefficient vector, contiguous: the modulators' CMD (4), MODE (4), PSET
#: (4), then the front wheels' steer angle [rad], the accelerator [%], and TSC1's override mode and
#: torque [N m] (docs/model.md, The drive).
INPUTS_AT = coefficients.vehicle_slot(coefficients.KV.CMD0)
N_VALVE_INPUTS = 12
STEER_INPUT = int(coefficients.KV.STEER) - int(coefficients.KV.CMD0)
ACCEL_INPUT = int(coefficients.KV.ACCEL) - int(coefficients.KV.CMD0)
TSC1_MODE_INPUT = int(coefficients.KV.TSC1_MODE) - int(coefficients.KV.CMD0)
TSC1_TORQUE_INPUT = int(coefficients.KV.TSC1_TORQUE) - int(coefficients.KV.CMD0)
N_INPUTS = TSC1_TORQUE_INPUT + 1
NO_INPUTS = np.zeros((0, N_INPUTS))


def valve_input_row(
    bits: tuple[int, ...], setpoints_kpa: tuple[float | None, ...], steer_rad: float = 0.0
) -> np.ndarray:
    """One frame's inputs as :meth:`Integrator.advance_many` takes them: per wheel the command bits,
    the mode (1: the setpoint rules) and the setpoint [Pa gauge]; the road-wheel steer angle [rad]."""
    row = np.zeros(N_INPUTS)
    write_inputs(row, bits, setpoints_kpa)
    row[STEER_INPUT] = steer_rad
    return row


def write_inputs(row: np.ndarray, bits: tuple[int, ...], setpoints_kpa: tuple[float | None, ...]) -> None:
    """Fill the modulators' part of ``row`` (a row of inputs, or the coefficients' slice of them) in
    place; the steer angle stays.

    Per wheel, nonzero command bits win over a setpoint (docs/model.md, Modulator, (M3)): the setpoint
    then stays unused."""
    b0, b1, b2, b3 = bits
    row[0], row[1], row[2], row[3] = b0, b1, b2, b3
    for j in range(4):
        sp = setpoints_kpa[j]
        row[4 + j], row[8 + j] = (0.0, 0.0) if sp is None or bits[j] else (1.0, sp * 1e3)


@dataclass(frozen=True)
class SolverSettings:
    """Tolerances and limits of the integrator (by default the tolerances suggested for the model:
    1 Pa, 1e-8 m, 1e-5 m/s, relative 1e-6; for the vehicle's states, below the resolution of
    what is sent or judged: 1e-4 rad/s, 1e-5 m/s, 1 mm, 1e-4 m/s^2 and 1e-4 of an opening)."""

    rtol: float = 1e-6
    atol_pressure_pa: float = 1.0
    atol_stroke_m: float = 1e-8
    atol_velocity_m_s: float = 1e-5
    atol_wheel_rad_s: float = 1e-4
    atol_speed_m_s: float = 1e-5
    atol_distance_m: float = 1e-3
    atol_decel_m_s2: float = 1e-4
    #: The engine's torque [N m]: EEC1 carries it to 1 % of 1900 N m.
    atol_torque_nm: float = 0.1
    atol_opening: float = 1e-4
    atol_lateral_m_s: float = 1e-5
    atol_yaw_rate_rad_s: float = 1e-5
    atol_heading_rad: float = 1e-5
    #: X and Y are quadratures of the speeds, whose errors the step control holds: this keeps them
    #: out of it (a straight run's X, which dist already measures, would otherwise change its steps).
    atol_position_m: float = 1.0
    #: "analytic" (emulator.model.derivatives) or "finite-differences" (colored, emulator.solver.jacobian).
    jacobian: str = "analytic"
    #: Finite-difference step relative to max(|y|, typical); sqrt of machine epsilon.
    fd_rel_step: float = float(np.sqrt(np.finfo(float).eps))
    #: The "typical" magnitude of a state, for its difference step, as a multiple of its atol.
    typical_over_atol: float = 1e3
    #: First step of a run [s].
    h_initial_s: float = 1e-5
    #: A step this short is accepted even if its error estimate is too large [s] (see rodas.advance).
    h_floor_s: float = 1e-6
    #: A step that moves a rod onto or off a cover may be at most this long [s] (see rodas.advance).
    event_step_s: float = 1e-4
    #: Smallest step before the frame is given up (only steps that fail outright go below h_floor) [s].
    h_min_s: float = 1e-14
    #: Most steps (accepted or rejected) in one frame.
    max_steps_per_frame: int = 500_000

    def atol(self) -> np.ndarray:
        a = np.empty(N_STATES)
        a[:N_PRESSURES] = self.atol_pressure_pa
        a[list(STROKES)] = self.atol_stroke_m
        a[list(VELOCITIES)] = self.atol_velocity_m_s
        a[list(WHEELS)] = self.atol_wheel_rad_s
        a[S.vx] = self.atol_speed_m_s
        a[S.dist] = self.atol_distance_m
        a[S.af] = self.atol_decel_m_s2
        a[list(VALVES)] = self.atol_opening
        a[S.vy] = self.atol_lateral_m_s
        a[S.r] = self.atol_yaw_rate_rad_s
        a[S.psi] = self.atol_heading_rad
        a[S.X] = a[S.Y] = a[S.s] = self.atol_position_m
        a[S.ayf] = self.atol_decel_m_s2
        a[S.te] = self.atol_torque_nm
        a[list(HELD)] = 1.0  # set at a frame's start, no rate: nothing for the step control
        return a


def unrolled_flag(lu, brake_lu) -> np.ndarray:
    """[1] if :mod:`.lu_unrolled` was generated for this structure (the whole and its brake block),
    else [0] (with a warning)."""
    if (lu_codegen.fingerprint(lu), lu_codegen.fingerprint(brake_lu)) == (
        lu_unrolled.FINGERPRINT,
        lu_unrolled.BRAKE_FINGERPRINT,
    ):
        return np.ones(1, dtype=np.int64)
    warnings.warn(
        "emulator/solver/lu_unrolled.py does not match the model's Jacobian pattern: using the slower "
        "generic sparse LU; regenerate with `python -m emulator.solver.lu_codegen`",
        stacklevel=2,
    )
    return np.zeros(1, dtype=np.int64)


@functools.cache
def _structure() -> tuple[Structure, np.ndarray, np.ndarray]:
    """The model's Jacobian structure and the packed index arrays the compiled code walks: fixed by
    the model, so built once per process (a few ms: a short offline run would spend more on it
    than on integrating). The arrays are only read."""
    st = Structure()
    jac_idx = packed.pack((st.group_ptr, st.group_cols, st.col_ptr, st.row_idx))
    return st, jac_idx, st.lu.packed(unrolled_flag(st.lu, st.brake_lu))


class SolverError(RuntimeError):
    """The integrator could not complete a frame."""


@dataclass
class FrameStats:
    """What one frame cost the integrator."""

    accepted: int
    rejected: int
    rhs_evals: int
    jac_evals: int
    forced: int
    dense_lu: int
    events: int


class Integrator:
    """Advances the model by fixed frames with the input held over each (zero-order hold)."""

    def __init__(
        self,
        coefficients: np.ndarray,
        y0: np.ndarray,
        frame_s: float,
        settings: SolverSettings | None = None,
    ) -> None:
        if frame_s <= 0.0:
            raise ValueError(f"frame_s must be positive, got {frame_s}")
        self.settings = settings or SolverSettings()
        if self.settings.jacobian not in JACOBIANS:
            choices = ", ".join(JACOBIANS)
            raise ValueError(f"jacobian must be one of {choices}, got {self.settings.jacobian!r}")
        self.coefficients = np.ascontiguousarray(coefficients, dtype=np.float64)
        self.frame_s = float(frame_s)
        y0 = np.asarray(y0, dtype=np.float64)
        if y0.shape != (N_STATES,):
            raise ValueError(f"state must have {N_STATES} entries, got shape {y0.shape}")
        s = self.settings
        self._structure, self._jac_idx, self._lu_idx = _structure()
        self._state = frame_state.new(N_STATES)
        r = self._state[0]
        r["rtol"], r["fd_step"], r["h_floor"] = s.rtol, s.fd_rel_step, s.h_floor_s
        r["h_min"], r["h_event"] = s.h_min_s, s.event_step_s
        r["fd_jacobian"] = int(s.jacobian == "finite-differences")
        r["max_steps"], r["n_pressures"], r["n_norm"] = s.max_steps_per_frame, N_PRESSURES, N_BRAKE_STATES
        r["h"] = s.h_initial_s
        r["atol"] = s.atol()
        r["typical"] = r["atol"] * s.typical_over_atol
        r["y"] = y0
        #: The model's state: a view of the record's, advanced in place.
        self.y = self._state["y"][0]
        #: The frame's statistics, a view of the record's fields (read at once: 0.8 us a frame, against
        #: 5.3 us field by field).
        self._stats = self._state[list(frame_state.STATS)]
        self.frame_index = 0

    @property
    def controller(self) -> tuple[float, float, float, float]:
        """The step-size controller: proposed step, last accepted step, its error, accepted steps."""
        r = self._state[0]
        return float(r["h"]), float(r["h_acc"]), float(r["err_acc"]), float(r["n_acc"])

    @property
    def t(self) -> float:
        """Simulated time [s] of the current state: frame_index * frame_s."""
        return self.frame_index * self.frame_s

    def advance(self, yh_m: float) -> FrameStats:
        """Integrate one frame with plunger travel ``yh_m`` [m] held; returns its cost."""
        status = rodas.advance(
            self._state, float(yh_m), self.frame_s, self.coefficients, self._jac_idx, self._lu_idx
        )
        if status != rodas.OK:
            raise self.failure(status, float(yh_m))
        self.frame_index += 1
        return FrameStats(*self._stats[0].tolist())

    def restart_vehicle(self, v_mps: float) -> None:
        """Put the vehicle at ``v_mps`` [m/s] with every wheel rolling, distance and load transfer 0; the
        brake's states and the valves' openings stay. The step size starts afresh (the state jumped)."""
        vehicle_at(self.y, self.coefficients, v_mps)
        self._state[0]["h"] = self.settings.h_initial_s

    def skip_frame(self) -> None:
        """Move on one frame without integrating (after a :class:`SolverError`: the state stays where
        it got, simulated time goes on)."""
        self.frame_index += 1

    def advance_many(
        self, yh_m: np.ndarray, valve_inputs: np.ndarray | None = None, stop: tuple[int, float] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Integrate one frame per entry of ``yh_m`` [m] in one call into compiled code.

        The same steps as calling :meth:`advance` for each (bit-identical); for
        offline runs, where the inputs are known ahead. ``valve_inputs``: a row
        per frame of the modulators' inputs (:func:`valve_input_row`), or None to
        keep the coefficients' own. ``stop``: (state index, value): end after the
        first frame whose end state is at or below the value (fewer rows returned).
        Returns the end state of every frame run and its (accepted, rejected) steps.
        """
        yh = np.ascontiguousarray(yh_m, dtype=np.float64)
        rows = NO_INPUTS if valve_inputs is None else np.ascontiguousarray(valve_inputs, dtype=np.float64)
        if len(rows) not in (0, len(yh)):
            raise ValueError(f"{len(rows)} rows of valve inputs for {len(yh)} frames")
        y_out = np.empty((len(yh), len(self.y)))
        steps = np.zeros((len(yh), 3), dtype=np.int64)
        stop_index, stop_at = (-1, 0.0) if stop is None else (int(stop[0]), float(stop[1]))
        status, frames = rodas.advance_frames(
            self._state,
            yh,
            self.frame_s,
            self.coefficients,
            self._jac_idx,
            self._lu_idx,
            y_out,
            steps,
            rows,
            INPUTS_AT,
            stop_index,
            stop_at,
        )
        self.frame_index += frames
        if status != rodas.OK:
            raise self.failure(status, float(yh[frames]))
        return y_out[:frames], steps[:frames, :2]

    def kernel_args(self) -> tuple[np.ndarray, float, np.ndarray, np.ndarray, np.ndarray]:
        """(record, frame [s], coefficients, Jacobian and LU index lists): the arguments of
        :func:`.rodas.advance`, for compiled code that runs frames itself (:mod:`emulator.runner.abs_loop`).
        Such code counts the frames it ran into ``frame_index`` and raises :meth:`failure`."""
        return self._state, self.frame_s, self.coefficients, self._jac_idx, self._lu_idx

    def failure(self, status: int, yh_m: float) -> SolverError:
        """The error of a frame that ended with ``status`` (not OK) at ``frame_index``."""
        reason = "step size underflow" if status == rodas.STEP_TOO_SMALL else "too many steps"
        where = f"frame {self.frame_index} (t = {self.t:.3f} s, yh = {yh_m * 1e3:.3f} mm)"
        return SolverError(f"{where}: {reason}")

    def warm_up(self) -> None:
        """Compile (or load from the cache) everything :meth:`advance` runs, on a copy."""
        probe = Integrator(self.coefficients, self.y, self.frame_s, self.settings)
        probe.advance(0.0)
        probe.advance_many(np.zeros(1))
        probe.advance_many(np.zeros(1), np.zeros((1, N_INPUTS)))


def make_integrator(
    params: ParameterSet,
    *,
    frame_s: float,
    settings: SolverSettings | None = None,
    drained: tuple[str, ...] = (),
    coeffs: np.ndarray | None = None,
    v0_mps: float = 0.0,
) -> Integrator:
    """An integrator at the initial state of ``params`` (reservoirs in ``drained`` empty), the
    vehicle of ``coeffs`` (by default the bundled one, standing) at ``v0_mps`` [m/s]."""
    c = VehicleSetup().coefficients(params) if coeffs is None else coeffs
    radius = c[coefficients.vehicle_slot(coefficients.KV.R)]
    y0 = states.initial_state(
        coefficients.supply_pressure_abs(params),
        params.si("air.p_a"),
        drained,
        v0_mps=v0_mps,
        wheel_radius_m=radius,
    )
    return Integrator(c, y0, frame_s, settings)
