"""The derived coefficient vector the compiled right-hand side reads.

:func:`build` turns a validated :class:`ParameterSet` into one float64 array
indexed by :class:`K`: throttle coefficients psi [m^3/s], volumes [m^3],
areas [m^2], springs [N/m], forces [N], lengths [m], all SI. The brake
chambers S1..S4 have a block of :class:`KC` slots each, so that one chamber
can differ from the others (faults).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from enum import IntEnum
from typing import Protocol

import numpy as np

from emulator.model.flow import (
    circle_area,
    long_pipe_chamber_volume,
    pipe_flow_coefficient,
    psi,
    segment_flow_coefficient,
)
from emulator.model.parameters import ParameterSet
from emulator.model.states import CHAMBERS, N_PRESSURES, S


class Surface(Protocol):
    """A road surface as the tyres see it: Burckhardt's coefficients (docs/model.md, Tyres [V-7])."""

    c1: float
    c2: float
    c3: float


class Road(Protocol):
    """The surfaces under the wheels (:class:`emulator.vehicle.parameters.Road` is one)."""

    def per_wheel(self) -> Sequence[Surface]:
        """Surfaces under fl, fr, rl, rr."""
        ...


class K(IntEnum):
    """Slots of the coefficient vector."""

    PA = 0  # atmospheric pressure [Pa]
    SHAPE = 1  # 1.13 of eq. (45)
    VZ1 = 2
    VZ2 = 3
    VZ3 = 4
    PSI5 = 5  # segment psi of long pipes 5, 6, 8, 9
    PSI6 = 6
    PSI8 = 7
    PSI9 = 8
    VL5 = 9  # internal chamber volume of long pipes
    VL6 = 10
    VL8 = 11
    VL9 = 12
    PSI10 = 13  # short pipes
    PSI14 = 14
    PSI18 = 15
    PSI20 = 16
    PSI21 = 17
    VW = 18
    V11 = 19
    V12 = 20
    V13 = 21
    V21 = 22
    V22 = 23
    CH = 24
    C1 = 25
    C2 = 26
    C3 = 27
    C4 = 28
    F10 = 29
    F20 = 30
    F30 = 31
    F40 = 32
    A12 = 33
    A21 = 34
    A22 = 35
    A31 = 36
    A32 = 37
    A41 = 38
    A42 = 39
    CA1 = 40  # clearances a1, a2, a3
    CA2 = 41
    CA3 = 42
    Q1 = 43
    Q2 = 44
    Q3 = 45
    Q4 = 46
    PSI_D1 = 47  # psi of the fully open channels (31)
    PSI_O1 = 48
    PSI_D2 = 49
    PSI_O2 = 50
    PSI13 = 51
    VR1 = 52  # relay chambers
    VR2 = 53
    VR4 = 54
    AR = 55  # relay piston area pi D^2 / 4
    CR = 56
    YR_MAX = 57
    PSI_R = 58  # psi of f_rmax
    RELAY_SWITCHING = 59  # 1.0: paper's switching exhaust; 0.0: proportional
    # Fault slots (healthy: off); set only by emulator.faults.pneumatic
    Y1_FIXED_ON = 60  # 1.0: brake-valve section 1's piston held at Y1_FIXED [m]
    Y1_FIXED = 61
    Y2_FIXED_ON = 62  # the same for section 2
    Y2_FIXED = 63
    RELAY_STUCK = 64  # RELAY_FREE, RELAY_STUCK_CLOSED or RELAY_STUCK_OPEN
    AIR_SCALE = 65  # kappa R T of the air [m^2/s^2], for leak orifices (leak_psi)
    CHOKE = 66  # the 0.654 of psi, likewise
    CHAMBER0 = 67  # first slot of S1's block; S_j's block starts at CHAMBER0 + j * KC_STRIDE


class KC(IntEnum):
    """Offsets within one brake chamber's block."""

    FE = 0  # effective membrane area F_e [m^2]
    V0 = 1
    C = 2
    CP = 3
    BP = 4
    M = 5
    P = 6
    S = 7


KC_STRIDE = len(KC)
#: psi of a leak orifice from pressure state i to atmosphere is c[LEAK0 + i] (0: no leak) ...
LEAK0 = int(K.CHAMBER0) + 4 * KC_STRIDE
#: ... and c[VOLUME0 + i] the fixed volume of state i [m^3] (0 for the brake chambers: variable).
VOLUME0 = LEAK0 + N_PRESSURES


class KV(IntEnum):
    """Slots of the vehicle's block (docs/model.md, Vehicle), from VEHICLE0; per-wheel slots are
    the first of four (fl, fr, rl, rr): ``KV.J0 + j``."""

    M = 0  # vehicle mass [kg]
    G = 1  # gravity [m/s^2]
    L = 2  # wheelbase [m]
    LF = 3  # centre of gravity behind the front axle [m]
    H = 4  # centre of gravity height [m]
    FR = 5  # rolling resistance coefficient [1]
    DRAG = 6  # 1/2 rho c_d A [kg/m]
    SIN_GRADE = 7  # sin of the road's grade (uphill positive) [1]
    V_STICK = 8  # below it a vehicle its brakes can hold on a grade is held at rest [m/s]
    TAU_P = 9  # pitch lag [s]
    R = 10  # rolling radius [m]
    EPS_W = 11  # width of the regularised sign [rad/s]
    V_EPS = 12  # [m/s]
    KMU = 13  # tyre factor on the surfaces [1]
    P_THR = 14  # push-out pressure, gauge [Pa]
    PSI_I = 15  # psi of the inlet and exhaust solenoids, fully open [m^3/s]
    PSI_E = 16
    TAU_V = 17  # solenoid lag [s]; 0: openings follow their commands at once
    DELTA = 18  # proportional band of the pressure-demand mode [Pa]
    J0 = 19  # wheel inertia [kg m^2], four
    KT0 = 23  # brake torque per pressure [N m/Pa], four
    C1_0 = 27  # the surface under each wheel: Burckhardt c1, c2, c3, four each
    C2_0 = 31
    C3_0 = 35
    # Inputs, held over a frame (set by the model stage)
    CMD0 = 39  # the wheel's command bits (1 B, 2 I, 4 E) as a number 0-7, four
    MODE0 = 43  # 1.0: the wheel follows its pressure setpoint; 0.0: its command bits, four
    PSET0 = 47  # pressure setpoint, gauge [Pa], four
    STEER = 51  # the front wheels' steer angle [rad], positive to the left
    ACCEL = 52  # the accelerator pedal [%], 0-100 (read only while the engine runs)
    TSC1_MODE = 53  # the engine's override by TSC1 (J1939-71): 0 none, 2 torque control, 3 torque limit
    TSC1_TORQUE = 54  # ... its requested torque [N m]
    # Faults: a valve's opening held (-1: free), at STUCK0 + 3 j + (0 B, 1 I, 2 E)
    STUCK0 = 55
    # The road plane (docs/model.md, The vehicle in the plane)
    TF = 67  # front track [m]
    TR = 68  # rear track [m]
    IZ = 69  # yaw inertia [kg m^2]
    KAPPA0 = 70  # weight of the lateral slip in the resultant slip, c_alpha / mu'(0), four [P-4]
    TAU_Y = 74  # lag of the lateral load transfer [s]
    HY = 75  # lever of the lateral load transfer, h_roll h [m]
    ROLL_GAIN = 76  # roll angle per lateral acceleration [rad/(m/s^2)], truth only
    STEER_RATIO = 77  # steering-wheel angle per road-wheel angle [1]
    # The drive (docs/model.md, The drive)
    ENGINE = 78  # 1.0: the engine runs (an accelerator is given); 0.0: off, no drive (Rule 3)
    N_CURVE0 = 79  # the full-load curve's corners [rad/s], five: idle, peak from, peak to, fall, governor
    T_CURVE0 = 84  # ... and its torques there [N m], five [D-1]
    T_MOTOR = 89  # drag at pedal 0 with the clutch closed [N m], positive
    TAU_E = 90  # lag of the actual torque [s]
    I_E = 91  # engine inertia [kg m^2]
    N_LAUNCH0 = 92  # launch: the slipping clutch holds the engine at this, pedal 0 [rad/s] ...
    N_LAUNCH_FULL = 93  # ... and at this, full pedal [rad/s] [D-2]
    GEAR_RATIO0 = 94  # gearbox ratios, gears 1-12 [1]
    I_AXLE = 106  # axle ratio [1]
    ETA = 107  # driveline efficiency [1]
    FIRST_GEAR = 108  # the gear it starts in and shifts down to
    N_UP = 109  # shift up above [rad/s]
    N_DOWN = 110  # shift down below [rad/s]
    T_SHIFT = 111  # a shift's time without torque [s]
    SLIP_HOLD = 112  # no shift while a drive wheel's slip exceeds it [1]
    T_REF = 113  # J1939's reference engine torque (SPN 544): TSC1's 100 % [N m]
    # The air supply (docs/model.md, The air supply), pressures gauge [Pa]
    Q_PER_SPEED = 114  # the compressor's free-air delivery per engine speed [m^3/s per rad/s]
    CUT_OUT = 115  # the governor: delivery stops at this supply pressure ...
    CUT_IN = 116  # ... and starts again at this
    VALVE_OPEN = 117  # the protection valve's circuits open at this supply pressure ...
    VALVE_CLOSE = 118  # ... and close at this
    V_SUP = 119  # the supply line's volume [m^3]
    PSI_CV = 120  # psi of each circuit's check valve [m^3/s]
    # Faults of the drive and the air supply: the governor held (-1 free, 0 idling, 1 delivering);
    # the most of its torque the engine gives [1]
    GOV_STUCK = 121
    TORQUE_FACTOR = 122
    # Set at each frame's start (emulator.model.drive): the engine's commanded torque [N m]
    T_CMD = 123
    # ... (emulator.model.air_supply): each circuit's flow into its reservoir over the frame, Z1, Z2,
    # Z3 [Pa m^3/s]
    Q_CIRCUIT0 = 124
    # Set by the integrator at each frame's start: 1.0 while the vehicle stands with every valve idle,
    # when the vehicle's rates are exact zeros and the right-hand side skips them
    IDLE = 127


#: The automated gearbox's gears [D-2].
GEARS = 12

#: First slot of the vehicle's block.
VEHICLE0 = VOLUME0 + N_PRESSURES
N_COEFFICIENTS = VEHICLE0 + int(KV.IDLE) + 1
#: A valve's opening that no fault holds.
VALVE_FREE = -1.0
#: A governor that no fault holds.
GOVERNOR_FREE = -1.0

RELAY_FREE = 0.0
RELAY_STUCK_CLOSED = 1.0  # inlet and exhaust shut
RELAY_STUCK_OPEN = 2.0  # inlet fully open, exhaust shut


def chamber_slot(j: int, offset: KC) -> int:
    """Index of ``offset`` in chamber S(j+1)'s block, j = 0..3."""
    return int(K.CHAMBER0) + j * KC_STRIDE + int(offset)


def membrane_area(d1: float, d2: float) -> float:
    """F_e = pi (D1^2 + D1 D2 + D2^2) / 12 [m^2] of a membrane (paper, after eq. (30))."""
    return math.pi * (d1 * d1 + d1 * d2 + d2 * d2) / 12.0


def vehicle_slot(slot: KV, j: int = 0) -> int:
    """Index of vehicle slot ``slot`` (+ ``j`` for the per-wheel ones) in the coefficient vector."""
    return VEHICLE0 + int(slot) + j


def set_vehicle(c: np.ndarray, vehicle: ParameterSet, road: Road, grade_pct: float = 0.0) -> None:
    """Write the vehicle set, the road under each wheel and the grade [%] into ``c``, in place."""
    v = vehicle.si
    theta = math.atan(grade_pct / 100.0)
    for slot, value in (
        (KV.M, v("vehicle.m")),
        (KV.G, v("vehicle.g")),
        (KV.L, v("vehicle.L")),
        (KV.LF, v("vehicle.l_f")),
        (KV.H, v("vehicle.h")),
        (KV.FR, v("vehicle.f_r")),
        (KV.DRAG, 0.5 * v("vehicle.rho") * v("vehicle.c_dA")),
        (KV.SIN_GRADE, math.sin(theta)),
        (KV.TAU_P, v("vehicle.tau_pitch")),
        (KV.R, v("wheels.r")),
        (KV.EPS_W, v("wheels.eps_omega")),
        (KV.V_EPS, v("wheels.v_eps")),
        (KV.V_STICK, v("wheels.v_stick")),
        (KV.KMU, v("tyre.k_mu")),
        (KV.P_THR, v("brakes.p_thr")),
        (KV.PSI_I, leak_psi(c, v("modulator.d_inlet"))),
        (KV.PSI_E, leak_psi(c, v("modulator.d_exhaust"))),
        (KV.TAU_V, v("modulator.tau_v")),
        (KV.DELTA, v("modulator.delta")),
        (KV.TF, v("vehicle.t_f")),
        (KV.TR, v("vehicle.t_r")),
        (KV.IZ, v("vehicle.I_z")),
        (KV.TAU_Y, v("vehicle.tau_roll")),
        (KV.HY, v("vehicle.h_roll") * v("vehicle.h")),
        (KV.ROLL_GAIN, v("vehicle.roll_gain")),
        (KV.STEER_RATIO, v("steering.ratio")),
        (KV.T_MOTOR, v("engine.T_motoring")),
        (KV.TAU_E, v("engine.tau")),
        (KV.I_E, v("engine.I_e")),
        (KV.N_LAUNCH0, v("engine.n_launch_0")),
        (KV.N_LAUNCH_FULL, v("engine.n_launch_full")),
        (KV.I_AXLE, v("driveline.i_axle")),
        (KV.ETA, v("driveline.eta")),
        (KV.FIRST_GEAR, v("driveline.first_gear")),
        (KV.N_UP, v("driveline.n_up")),
        (KV.N_DOWN, v("driveline.n_down")),
        (KV.T_SHIFT, v("driveline.t_shift")),
        (KV.SLIP_HOLD, v("driveline.slip_hold")),
        (KV.T_REF, v("engine.T_reference")),
        (KV.Q_PER_SPEED, v("air_supply.delivery") / v("air_supply.n_delivery")),
        (KV.CUT_OUT, v("air_supply.cut_out")),
        (KV.CUT_IN, v("air_supply.cut_in")),
        (KV.VALVE_OPEN, v("air_supply.valve_open")),
        (KV.VALVE_CLOSE, v("air_supply.valve_close")),
        (KV.V_SUP, v("air_supply.V_supply")),
        (KV.PSI_CV, leak_psi(c, v("air_supply.d_valve"))),
        (KV.GOV_STUCK, GOVERNOR_FREE),
        (KV.TORQUE_FACTOR, 1.0),
    ):
        c[vehicle_slot(slot)] = value
    for j in range(4):
        axle = "front" if j < 2 else "rear"
        c[vehicle_slot(KV.J0, j)] = v(f"wheels.J_{axle}")
        c[vehicle_slot(KV.KT0, j)] = v(f"brakes.k_T_{axle}")
    curve = ("idle", "peak_from", "peak_to", "fall", "governor")
    torques = (v("engine.T_idle"), v("engine.T_peak"), v("engine.T_peak"), v("engine.T_fall"), 0.0)
    for i, (corner, torque) in enumerate(zip(curve, torques, strict=True)):
        c[vehicle_slot(KV.N_CURVE0, i)] = v(f"engine.n_{corner}")
        c[vehicle_slot(KV.T_CURVE0, i)] = torque
    for g in range(GEARS):
        c[vehicle_slot(KV.GEAR_RATIO0, g)] = v(f"driveline.i_{g + 1}")
    c_alpha = (v("tyre.c_alpha_front"),) * 2 + (v("tyre.c_alpha_rear"),) * 2
    set_road(c, road, c_alpha)


def set_road(c: np.ndarray, road: Road, c_alpha: Sequence[float]) -> None:
    """Write the surfaces under the wheels into ``c``, in place, with each wheel's cornering
    stiffness per load ``c_alpha`` [1/rad] (fl, fr, rl, rr) [P-4]."""
    for j, surface in enumerate(road.per_wheel()):
        set_surface(c, j, surface, c_alpha[j])


def set_surface(c: np.ndarray, j: int, surface: Surface, c_alpha: float | None = None) -> None:
    """Put wheel ``j`` on ``surface``, in place: its Burckhardt coefficients, and the weight of its
    lateral slip kappa = c_alpha / mu'(0) [P-4], so that its cornering stiffness per load is
    ``c_alpha`` [1/rad] on every surface (None: the one it has, kept as the road changes)."""
    if c_alpha is None:
        c_alpha = c[vehicle_slot(KV.KAPPA0, j)] * initial_slope(c, j)
    c[vehicle_slot(KV.C1_0, j)] = surface.c1
    c[vehicle_slot(KV.C2_0, j)] = surface.c2
    c[vehicle_slot(KV.C3_0, j)] = surface.c3
    slope = initial_slope(c, j)
    if not slope > 0.0:
        raise ValueError(
            f"a surface with c1 c2 <= c3 (c1 {surface.c1}, c2 {surface.c2}, c3 {surface.c3}) has no grip"
        )
    c[vehicle_slot(KV.KAPPA0, j)] = c_alpha / slope


def initial_slope(c: np.ndarray, j: int) -> float:
    """mu'(0) = k_mu (c1 c2 - c3) of the surface under wheel ``j`` in ``c`` [1], eq. (V5) at 0."""
    c1, c2, c3 = (c[vehicle_slot(slot, j)] for slot in (KV.C1_0, KV.C2_0, KV.C3_0))
    return c[vehicle_slot(KV.KMU)] * (c1 * c2 - c3)


def build(params: ParameterSet, vehicle: ParameterSet, road: Road, grade_pct: float = 0.0) -> np.ndarray:
    """The coefficient vector of ``params`` (SI), with the vehicle set ``vehicle`` on ``road`` at
    ``grade_pct`` [%], every solenoid de-energised. The vehicle's layer
    (:class:`emulator.vehicle.setup.VehicleSetup`) loads the sets and calls this."""
    v = params.si
    c = np.zeros(N_COEFFICIENTS)

    def throttle(area: float) -> float:
        return psi(area, v("air.kappa"), v("air.R"), v("air.T"), v("flow.choke_coefficient"))

    bore, friction = v("pipes.bore"), v("pipes.lambda")
    bore_area = circle_area(bore)
    c[K.PA] = v("air.p_a")
    c[K.SHAPE] = v("flow.shape")
    c[K.VZ1], c[K.VZ2], c[K.VZ3] = v("containers.V_z1"), v("containers.V_z2"), v("containers.V_z3")
    for pipe, k_psi, k_vol in (
        (5, K.PSI5, K.VL5),
        (6, K.PSI6, K.VL6),
        (8, K.PSI8, K.VL8),
        (9, K.PSI9, K.VL9),
    ):
        length = v(f"pipes.pipe{pipe}_length")
        c[k_psi] = throttle(segment_flow_coefficient(length, bore, friction) * bore_area)
        c[k_vol] = long_pipe_chamber_volume(length, bore)
    for pipe, k_psi in ((10, K.PSI10), (14, K.PSI14), (18, K.PSI18), (20, K.PSI20), (21, K.PSI21)):
        length = v(f"pipes.pipe{pipe}_length")
        c[k_psi] = throttle(pipe_flow_coefficient(length, bore, friction) * bore_area)
    c[K.VW] = v("pipes.tee_volume")

    bv = "brake_valve."
    for slot, key in (
        (K.V11, "V11"),
        (K.V12, "V12"),
        (K.V13, "V13"),
        (K.V21, "V21"),
        (K.V22, "V22"),
        (K.CH, "ch"),
        (K.C1, "c1"),
        (K.C2, "c2"),
        (K.C3, "c3"),
        (K.C4, "c4"),
        (K.F10, "F10"),
        (K.F20, "F20"),
        (K.F30, "F30"),
        (K.F40, "F40"),
    ):
        c[slot] = v(bv + key)
    c[K.A12] = circle_area(v(bv + "D1"))
    c[K.A21] = c[K.A22] = circle_area(v(bv + "D2"))
    c[K.A31] = c[K.A32] = circle_area(v(bv + "D3"))
    c[K.A41] = c[K.A42] = circle_area(v(bv + "D4"))
    c[K.CA1], c[K.CA2], c[K.CA3] = v(bv + "a1"), v(bv + "a2"), v(bv + "a3")
    c[K.Q1], c[K.Q2] = v(bv + "q1"), v(bv + "q2")
    c[K.Q3] = c[K.Q1] - c[K.CA1]  # eq. (32)
    c[K.Q4] = c[K.Q2] - c[K.CA2]
    c[K.PSI_D1] = throttle(circle_area(v(bv + "d1d")))  # mu = 1
    c[K.PSI_O1] = throttle(circle_area(v(bv + "d1o")))
    c[K.PSI_D2] = throttle(circle_area(v(bv + "d2d")))
    c[K.PSI_O2] = throttle(circle_area(v(bv + "d2o")))
    c[K.PSI13] = throttle(circle_area(v(bv + "d13")))

    rv = "relay_valve."
    c[K.VR1], c[K.VR2], c[K.VR4] = v(rv + "V1"), v(rv + "V2"), v(rv + "V4")
    c[K.AR] = circle_area(v(rv + "D"))
    c[K.CR] = v(rv + "cr")
    c[K.YR_MAX] = v(rv + "yr_max")
    c[K.PSI_R] = throttle(circle_area(v(rv + "d_r")))
    c[K.RELAY_SWITCHING] = 1.0 if params.option("relay_valve.exhaust") == "switching" else 0.0

    bc = "brake_chambers."
    fe = membrane_area(v(bc + "D1j"), v(bc + "D2j"))
    for j in range(4):
        c[chamber_slot(j, KC.FE)] = fe
        c[chamber_slot(j, KC.V0)] = v(bc + "V0")
        c[chamber_slot(j, KC.C)] = v(bc + "c")
        c[chamber_slot(j, KC.CP)] = v(bc + "c_p")
        c[chamber_slot(j, KC.BP)] = v(bc + "b_p")
        c[chamber_slot(j, KC.M)] = v(bc + "m")
        c[chamber_slot(j, KC.P)] = v(bc + "P")
        c[chamber_slot(j, KC.S)] = v(bc + "s")

    c[K.AIR_SCALE] = v("air.kappa") * v("air.R") * v("air.T")
    c[K.CHOKE] = v("flow.choke_coefficient")
    for states, slot in (
        ((S.pz1,), K.VZ1),
        ((S.pz2,), K.VZ2),
        ((S.pz3,), K.VZ3),
        ((S.pl11, S.pl12, S.pl13), K.VL5),
        ((S.pl21, S.pl22, S.pl23), K.VL6),
        ((S.pl41, S.pl42, S.pl43), K.VL8),
        ((S.pl31, S.pl32, S.pl33), K.VL9),
        ((S.p11,), K.V11),
        ((S.p12,), K.V12),
        ((S.p13,), K.V13),
        ((S.p21,), K.V21),
        ((S.p22,), K.V22),
        ((S.pw,), K.VW),
        ((S.p1,), K.VR1),
        ((S.p2,), K.VR2),
        ((S.p4,), K.VR4),
    ):
        for state in states:
            c[VOLUME0 + int(state)] = c[slot]
    missing = [s.name for s in S if int(s) < N_PRESSURES and s not in CHAMBERS and c[VOLUME0 + int(s)] == 0.0]
    assert not missing, f"no volume for {missing}"
    set_vehicle(c, vehicle, road, grade_pct)
    c[vehicle_slot(KV.STUCK0) : vehicle_slot(KV.STUCK0) + 12] = VALVE_FREE
    return c


def leak_psi(c: np.ndarray, diameter_m: float) -> float:
    """psi [m^3/s] of a round orifice of ``diameter_m`` [m] (docs/model.md, Flow, mu = 1 as [A-3])."""
    return c[K.CHOKE] * circle_area(diameter_m) * math.sqrt(c[K.AIR_SCALE])


def supply_pressure_abs(params: ParameterSet) -> float:
    """p_s as an absolute pressure [Pa]: the set's gauge value plus p_a [A-8]."""
    return params.si("supply.p_s") + params.si("air.p_a")
