"""The reference stability controller: a plain ESC and RSC, a client of the plant as the reference ABS
is (docs/model.md, The reference stability controller).

It stands in for an EBS's stability function, for the demo, the tests and the scenarios. It reads
what an EBS reads, VDC2 (steering-wheel angle, yaw rate, lateral and longitudinal acceleration)
and the wheel speeds (through the reference ABS's speed estimate), and answers with a chamber
pressure setpoint per wheel (PRESSURE_DEMAND); the ABS keeps priority on a wheel it regulates
(its command bits win over a setpoint). Each frame:

- the yaw reference of the single-track model with the vehicle's nominal understeer gradient,
  r_ref = v delta / (L + K v^2), delta = delta_sw / i_s, bounded by ``mu_bound`` mu_est g / v
  (mu_est: the largest resultant acceleration of the last ``mu_memory_s``, over g, at least
  ``mu_min``);
- else oversteer, e = r - r_ref beyond ``deadband_rad_s`` (yawing left more than the reference, also with
  the wheel straight or counter-steered): the outer front wheel of that yaw is braked (the right
  front for e > 0), by ``gain_kpa_per_rad_s`` per rad/s beyond the band;
- understeer, |r| < |r_ref| - ``deadband_rad_s`` with r and r_ref of one sign: the inner rear wheel
  (judged first: an understeer's error has the sign of an oversteer the other way);
- roll-over (RSC): |a_y| + ``rsc_preview_s`` d|a_y|/dt (the lateral acceleration and its rise, the
  rise's part at most ``rsc_preview_cap`` of the threshold, so that a quick steer alone is not) above
  ``rsc_fraction`` of the roll-over threshold it knows (``rollover_mps2``): every wheel, by
  ``rsc_gain_kpa_per_mps2`` per m/s^2 beyond, to slow the truck;
- inactive below ``active_above_kmh``; every setpoint at most ``max_kpa``.
"""

from __future__ import annotations

import math
from dataclasses import astuple, dataclass

import cantools
import numpy as np

from emulator.bus import dbc
from emulator.kernel import kernel
from emulator.model.coefficients import KV, VEHICLE0
from emulator.model.parameters import ParameterSet
from emulator.model.states import S
from emulator.model.units import KMH_PER_MPS
from emulator.model.wheels import vehicle_rates
from emulator.testers.abs import as_carried

#: A wheel the controller leaves alone: no setpoint (PRESSURE_DEMAND "not available").
NO_SETPOINT = -1.0


@dataclass(frozen=True)
class EscSettings:
    """The controller's constants and what it knows of the vehicle (docs/model.md [P-10])."""

    wheelbase_m: float
    understeer_rad_per_mps2: float  # K, the nominal understeer gradient
    steering_ratio: float
    rollover_mps2: float  # the roll-over threshold it knows (the loaded truck's)
    deadband_rad_s: float = 0.05
    gain_kpa_per_rad_s: float = 2500.0
    max_kpa: float = 800.0
    active_above_kmh: float = 15.0
    mu_bound: float = 0.85
    mu_min: float = 0.3
    mu_memory_s: float = 1.0
    rsc_fraction: float = 0.8
    rsc_gain_kpa_per_mps2: float = 1000.0
    rsc_preview_s: float = 0.5  # the lateral acceleration it judges: a_y + this * da_y/dt ...
    rsc_preview_cap: float = 1.0  # ... the rise's part at most this fraction of the threshold
    gravity_mps2: float = 9.80665

    def as_array(self) -> np.ndarray:
        return np.array(astuple(self), dtype=np.float64)

    @classmethod
    def of(
        cls, vehicle: ParameterSet, rollover_of: ParameterSet | None = None, **extra: float
    ) -> EscSettings:
        """The settings for ``vehicle`` (its wheelbase, steering ratio and nominal understeer gradient
        (1/c_af - 1/c_ar)/g, [P-4]); the roll-over threshold of ``rollover_of`` (default: the same
        set), (m_f t_f + m_r t_r) g / (2 m h_y) (P8)."""
        v, r = vehicle.si, (rollover_of or vehicle).si
        g = v("vehicle.g")
        k = (1.0 / v("tyre.c_alpha_front") - 1.0 / v("tyre.c_alpha_rear")) / g
        m, length, l_f = r("vehicle.m"), r("vehicle.L"), r("vehicle.l_f")
        m_f, m_r = m * (length - l_f) / length, m * l_f / length
        h_y = r("vehicle.h_roll") * r("vehicle.h")
        rollover = (m_f * r("vehicle.t_f") + m_r * r("vehicle.t_r")) * r("vehicle.g") / (2 * m * h_y)
        return cls(length, k, v("steering.ratio"), rollover, gravity_mps2=g, **extra)


(
    SE_L,
    SE_K,
    SE_RATIO,
    SE_ROLLOVER,
    SE_BAND,
    SE_GAIN,
    SE_MAX,
    SE_ACTIVE_KMH,
    SE_MU_BOUND,
    SE_MU_MIN,
    SE_MU_MEMORY,
    SE_RSC_FRACTION,
    SE_RSC_GAIN,
    SE_RSC_PREVIEW,
    SE_RSC_CAP,
    SE_G,
) = range(16)
#: The controller's state: the friction estimate's running peak and its age [frames]; what it did
#: last (0 nothing, 1 oversteer, 2 understeer, 3 roll-over; for the trace); the last lateral
#: acceleration read (and whether there is one).
XE_MU, XE_MU_AGE, XE_MODE, XE_LAST_AY, XE_HAS_AY = 0, 1, 2, 3, 4
N_ESC_STATE = 5
NOTHING, OVERSTEER, UNDERSTEER, ROLLOVER = 0.0, 1.0, 2.0, 3.0


@kernel
def yaw_reference(v: float, delta: float, s) -> float:
    """r_ref = v delta / (L + K v^2) [rad/s] of the single-track model (docs/model.md, The reference
    stability controller)."""
    return v * delta / (s[SE_L] + s[SE_K] * v * v)


@kernel
def esc_step(x, s, frame_s: float, v: float, sw_rad: float, yaw: float, ay: float, ax: float, out) -> None:
    """One frame of the reference ESC and RSC: per wheel (fl, fr, rl, rr) the setpoint [kPa] into
    ``out``, or :data:`NO_SETPOINT`; from the speed estimate ``v`` [m/s] and VDC2's readings:
    steering-wheel angle ``sw_rad``, yaw rate ``yaw`` [rad/s], accelerations ``ay``, ``ax``
    [m/s^2]. ``x``: its state (XE_*), ``s``: its settings (SE_*). The rules are the module's."""
    for j in range(4):
        out[j] = NO_SETPOINT
    g = s[SE_G]
    seen = math.sqrt(ax * ax + ay * ay) / g
    memory = max(1.0, s[SE_MU_MEMORY] / frame_s)
    if seen >= x[XE_MU] or x[XE_MU_AGE] > memory:
        x[XE_MU], x[XE_MU_AGE] = seen, 0.0
    else:
        x[XE_MU_AGE] += 1.0
    x[XE_MODE] = NOTHING
    rise = (abs(ay) - abs(x[XE_LAST_AY])) / frame_s if x[XE_HAS_AY] != 0.0 else 0.0
    x[XE_LAST_AY], x[XE_HAS_AY] = ay, 1.0
    if v * KMH_PER_MPS < s[SE_ACTIVE_KMH]:
        return
    mu = max(s[SE_MU_MIN], x[XE_MU])
    r_ref = yaw_reference(v, sw_rad / s[SE_RATIO], s)
    bound = s[SE_MU_BOUND] * mu * g / v
    r_ref = min(max(r_ref, -bound), bound)
    band, gain, most = s[SE_BAND], s[SE_GAIN], s[SE_MAX]
    e = yaw - r_ref
    if yaw * r_ref > 0.0 and abs(yaw) < abs(r_ref) - band:  # understeer: the inner rear wheel
        inner = 2 if r_ref > 0.0 else 3
        out[inner] = min(most, gain * (abs(r_ref) - band - abs(yaw)))
        x[XE_MODE] = UNDERSTEER
    elif e > band:  # yawing left more than the reference: brake the right front
        out[1] = min(most, gain * (e - band))
        x[XE_MODE] = OVERSTEER
    elif e < -band:
        out[0] = min(most, gain * (-e - band))
        x[XE_MODE] = OVERSTEER
    limit = s[SE_RSC_FRACTION] * s[SE_ROLLOVER]
    ahead = min(s[SE_RSC_PREVIEW] * max(0.0, rise), s[SE_RSC_CAP] * s[SE_ROLLOVER])
    judged = abs(ay) + ahead  # from the rise of the lateral acceleration
    if judged > limit:  # roll-over: slow the truck on every wheel
        p = min(most, s[SE_RSC_GAIN] * (judged - limit))
        for j in range(4):
            out[j] = max(out[j], p)
        x[XE_MODE] = ROLLOVER


@dataclass
class ReferenceEsc:
    """The controller's state across frames; :meth:`step` once a frame of ``frame_s``."""

    frame_s: float
    settings: EscSettings

    def __post_init__(self) -> None:
        self.settings_array = self.settings.as_array()
        self.state = np.zeros(N_ESC_STATE)
        self._out = np.zeros(4)

    def step(self, v_mps: float, sw_rad: float, yaw: float, ay: float, ax: float) -> tuple[float | None, ...]:
        """The setpoints [kPa] (None: none) for this frame's speed estimate and VDC2 readings."""
        esc_step(self.state, self.settings_array, self.frame_s, v_mps, sw_rad, yaw, ay, ax, self._out)
        return tuple(None if p < 0.0 else float(p) for p in self._out)


#: VDC2's signals an ESC reads, in :func:`esc_step`'s order.
VDC2_SIGNALS = ("SteerWheelAngle", "YawRate", "LateralAcceleration", "LongitudinalAcceleration")


def vdc2_format(db: cantools.database.can.Database | None = None) -> np.ndarray:
    """How VDC2 carries each reading of :data:`VDC2_SIGNALS`: rows [scale, offset, lowest raw,
    highest raw] (the DBC's), for :func:`read_vdc2`."""
    m = dbc.message(db or dbc.default(), "VDC2")
    rows = []
    for name in VDC2_SIGNALS:
        raw = dbc.Raw.of(m.get_signal_by_name(name))
        rows.append([raw.scale, raw.offset, raw.low, raw.high])
    return np.array(rows, dtype=np.float64)


@kernel
def read_vdc2(y, c, fmt, rates, out) -> None:
    """VDC2's readings at state ``y`` as the bus carries them (``fmt``: :func:`vdc2_format`): the
    steering-wheel angle [rad], the yaw rate [rad/s], the lateral acceleration a_y and the
    accelerometer's a_x + g sin(theta) [m/s^2], into ``out``; ``rates``: work space (a state)."""
    b = VEHICLE0
    vehicle_rates(y, c, rates)
    sw = c[b + KV.STEER] * c[b + KV.STEER_RATIO]
    ay = rates[S.vy] + y[S.vx] * y[S.r]
    ax = rates[S.vx] - y[S.vy] * y[S.r] + c[b + KV.G] * c[b + KV.SIN_GRADE]
    values = (sw, y[S.r], ay, ax)
    for i in range(4):
        out[i] = as_carried(values[i], fmt[i])
