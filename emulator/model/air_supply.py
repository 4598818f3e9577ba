"""The air supply (docs/model.md, The air supply): compressor, governor and four-circuit protection
valve, pure compiled functions.

The seed's reservoirs are never refilled ("shut-off valves closed"). With the engine running the
compressor stands behind them: it delivers free air in proportion to the engine's speed (S1) into
the supply line, unless the governor has cut it out; the supply line feeds Z1, Z2 and Z3 through
the protection valve, one check valve each (S2), open while the supply line's pressure allows it.

All of it is decided at each frame's start (:func:`supply_frame`), as the engine's and the
gearbox's controllers are: the governor and the circuits by their hysteresis, and the supply
line's pressure over the frame in :data:`SUBSTEPS` explicit steps with the reservoirs at their
frame-start pressures (the line's 2 L against the reservoirs' 20-40 L: its time constant through
a check valve is about 25 ms, a step's 1 ms). Each circuit's mean flow over the frame then feeds
its reservoir as a source held over the frame (S3): air is conserved exactly (what the line
gives, a reservoir gets), and the brake's implicit system keeps its structure: coupled to the
supply line, the three circuits' reservoirs would fill the Newton matrix's LU from 376 to 625
multiply-adds for every run, the engine running or not.

Units as in the pneumatic model: pressures absolute [Pa] (the thresholds gauge), flows [Pa m^3/s]
(p V per second, isothermal), so that a volume V gains dp/dt = q / V. With the engine off (Rule 3)
nothing here flows and nothing changes.
"""

from __future__ import annotations

from emulator.kernel import kernel
from emulator.model.coefficients import KV, VEHICLE0, K
from emulator.model.drive import engine_speed
from emulator.model.flow import g
from emulator.model.states import S

#: The reservoirs the protection valve feeds, in the order of the circuits cv1..cv3.
RESERVOIRS = (S.pz1, S.pz2, S.pz3)
CIRCUITS = (S.cv1, S.cv2, S.cv3)
VOLUMES = (K.VZ1, K.VZ2, K.VZ3)
#: Explicit steps of the supply line's pressure per frame.
SUBSTEPS = 10


@kernel(inline="always")
def compressor_flow(y, c) -> float:
    """The compressor's delivery into the supply line [Pa m^3/s], (S1): p_a Q n_e / n_rated while
    the governor has it delivering and the engine runs; else 0."""
    if c[VEHICLE0 + KV.ENGINE] == 0.0 or y[S.governor] == 0.0:
        return 0.0
    return c[K.PA] * c[VEHICLE0 + KV.Q_PER_SPEED] * engine_speed(y, c)


@kernel(inline="always")
def check_valve_flow(p_sup: float, y, c, i: int) -> float:
    """Circuit ``i``'s flow into its reservoir at the supply pressure ``p_sup`` [Pa m^3/s], (S2):
    psi g(p_sup, p_z) while the circuit is open and the line is above the reservoir; else 0 (a
    check valve: never back)."""
    z = RESERVOIRS[i]
    if y[CIRCUITS[i]] == 0.0 or p_sup <= y[z]:
        return 0.0
    return c[VEHICLE0 + KV.PSI_CV] * g(p_sup, y[z], c[K.SHAPE])


@kernel
def supply_frame(y, c, frame_s: float) -> None:
    """At a frame's start, in place: the governor (cut out at or above CUT_OUT, in at or below
    CUT_IN, the supply line's gauge pressure), the circuits (open at or above VALVE_OPEN, closed at
    or below VALVE_CLOSE), the supply line's pressure at the frame's end and each circuit's mean
    flow over it (``KV.Q_CIRCUIT0``), (S1)-(S3). Engine off: no flow."""
    b = VEHICLE0
    for i in range(3):
        c[b + KV.Q_CIRCUIT0 + i] = 0.0
    if c[b + KV.ENGINE] == 0.0:
        return
    p = y[S.p_sup] - c[K.PA]
    if c[b + KV.GOV_STUCK] >= 0.0:  # a fault holds it
        y[S.governor] = c[b + KV.GOV_STUCK]
    elif p >= c[b + KV.CUT_OUT]:
        y[S.governor] = 0.0
    elif p <= c[b + KV.CUT_IN]:
        y[S.governor] = 1.0
    for cv in CIRCUITS:
        if p >= c[b + KV.VALVE_OPEN]:
            y[cv] = 1.0
        elif p <= c[b + KV.VALVE_CLOSE]:
            y[cv] = 0.0
    q_in = compressor_flow(y, c)
    h = frame_s / SUBSTEPS
    p_sup = y[S.p_sup]
    for _ in range(SUBSTEPS):
        out = 0.0
        for i in range(3):
            q = check_valve_flow(p_sup, y, c, i)
            c[b + KV.Q_CIRCUIT0 + i] += q * h
            out += q
        p_sup += (q_in - out) * h / c[b + KV.V_SUP]
    y[S.p_sup] = p_sup
    for i in range(3):
        c[b + KV.Q_CIRCUIT0 + i] /= frame_s


@kernel
def supply_rates(y, c, out) -> None:
    """Each reservoir's gain from its circuit, held over the frame: q_i / V_z (S3); the supply's
    held states' rates 0."""
    b = VEHICLE0
    for i in range(3):
        q = c[b + KV.Q_CIRCUIT0 + i]
        if q != 0.0:
            out[RESERVOIRS[i]] += q / c[VOLUMES[i]]
    for s in (S.p_sup, S.governor, S.cv1, S.cv2, S.cv3):
        out[s] = 0.0


@kernel
def supply_jacobian(y, c, jac) -> None:
    """The supply's held rows of d(rhs)/dy: 0 (its sources are held over the frame: no partials)."""
    for s in (S.p_sup, S.governor, S.cv1, S.cv2, S.cv3):
        jac[s, s] = 0.0
