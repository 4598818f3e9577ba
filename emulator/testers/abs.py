"""The reference ABS: a plain slip-threshold controller, a client of the plant (docs/model.md, Reference ABS).

It stands in for the EBS under test, as the demo's tester stands in for the
driver's foot. It sees only what an EBS sees, the wheel-speed sensors' readings
[km/h] once a frame, and answers with the three solenoid commands of each
wheel's modulator. The emulator never depends on it: EBS software under test
replaces it.

Per wheel, each frame:
- the vehicle speed is estimated from the fastest plausible wheel, falling no
  faster than a learned slope: ``max_decel_mps2`` at first, then, each time
  the wheels come back after the estimate had to extrapolate, the mean
  deceleration seen over that span (with a margin), so that on ice the
  estimate does not fall away from a vehicle that hardly slows;
- dump (B+E) when the slip exceeds ``dump_slip`` or the wheel decelerates
  faster than ``dump_decel_mps2``; hold (B) when the slip is above
  ``hold_slip``; otherwise pass (the pedal's pressure), re-applying;
- but hold, rather than dump or re-apply, while the wheel spins back up
  faster than ``reaccel_mps2``: it is recovering, and its speed is not yet
  the vehicle's (the "+a" phase of a classic ABS cycle);
- inactive (pass) below ``active_above_kmh``;
- a wheel whose reading falls faster than any wheel can (``implausible_mps2``,
  a sensor dropout reads 0 at once) is taken as a failed sensor: that wheel
  passes (no ABS on it) for the rest of the stop, and is left out of the
  speed estimate;
- every wheel held or dumped for longer than ``stale_s``: the estimate has
  run away above the vehicle (a slope learned from a recovery that never
  reached the vehicle's speed reads every wheel as slipping, and the brakes
  stay held). It is put back on the fastest wheel, falling at
  ``max_decel_mps2`` until the next recovery teaches a slope again;
- every wheel reading 0 for ``rest_s``: the vehicle stands, the stop is over;
  the controller starts afresh (the next stop, after a restart, is a new one).
"""

from __future__ import annotations

from dataclasses import astuple, dataclass, field

import cantools
import numpy as np

from emulator.bus import dbc
from emulator.bus.sensors import positive_part, wheel_speeds_kmh
from emulator.kernel import kernel
from emulator.model.coefficients import K
from emulator.model.states import S
from emulator.model.units import KMH_PER_MPS

KMH = 1.0 / KMH_PER_MPS  # [m/s per km/h]

#: Command bits of one modulator (docs/model.md, Modulator): B backup, I inlet, E exhaust.
BACKUP, INLET, EXHAUST = 1, 2, 4
PASS, HOLD, DUMP = 0, BACKUP, BACKUP | EXHAUST


@dataclass(frozen=True)
class AbsSettings:
    """Thresholds of the reference ABS (docs/model.md, Reference ABS [V-10])."""

    dump_slip: float = 0.20  # [1]
    hold_slip: float = 0.10  # [1]
    dump_decel_mps2: float = 40.0  # wheel deceleration, as r dw/dt [m/s^2]
    active_above_kmh: float = 10.0  # [km/h]
    max_decel_mps2: float = 9.81  # fastest fall of the speed estimate [m/s^2]: 1 g
    min_decel_mps2: float = 0.3  # slowest learned fall of the estimate [m/s^2]
    decel_margin: float = 1.2  # the learned slope: this times the deceleration seen ...
    decel_margin_mps2: float = 0.2  # ... plus this [m/s^2]
    reaccel_mps2: float = 5.0  # a wheel spinning up faster than this is recovering [m/s^2]
    learn_after_s: float = 0.05  # an extrapolation shorter than this teaches nothing [s]
    implausible_mps2: float = 300.0  # a reading falling faster is a failed sensor [m/s^2]
    rest_s: float = 1.0  # every wheel at 0 for this long: the stop is over [s]
    stale_s: float = 0.3  # every wheel held or dumped for longer: the estimate is too high [s]
    yaw_limit: float = 0.0  # 1: limit the yaw moment on split-mu (front high side, rear select-low)
    yaw_ramp_kpa_s: float = 150.0  # the high-mu front wheel: at most the low side's plus this ramp
    yaw_band_kpa: float = 20.0  # ... held within this band above it, dumped beyond

    def as_array(self) -> np.ndarray:
        """The thresholds in field order, as the compiled step reads them (the ST_* slots)."""
        return np.array(astuple(self), dtype=np.float64)


# The settings' slots in AbsSettings.as_array (its field order).
(
    ST_DUMP_SLIP,
    ST_HOLD_SLIP,
    ST_DUMP_DECEL,
    ST_ACTIVE_KMH,
    ST_MAX_DECEL,
    ST_MIN_DECEL,
    ST_MARGIN,
    ST_MARGIN_MPS2,
    ST_REACCEL,
    ST_LEARN_S,
    ST_IMPLAUSIBLE,
    ST_REST_S,
    ST_STALE_S,
    ST_YAW_LIMIT,
    ST_YAW_RAMP,
    ST_YAW_BAND,
) = range(16)

# The controller's state across frames, one float array (compiled code has no None):
#: 1 once the stop has an estimate and a slope (before: none, as after a reset)
X_STARTED = 0
#: the vehicle-speed estimate [m/s]
X_V_REF = 1
#: the slope the estimate falls at when no wheel holds it up [m/s^2] ...
X_DECEL = 2
#: ... and the last frame (index, estimate [m/s]) at which a wheel did
X_ANCHOR_FRAME, X_ANCHOR_V = 3, 4
#: frames of this stop; frames in a row with every wheel reading 0; with every wheel held or dumped
X_FRAMES, X_STANDING, X_HELD = 5, 6, 7
#: 1 once a reading has been seen; the last readings [m/s] (4); the wheels taken as failed (4, 0 or 1)
X_HAS_LAST, X_LAST, X_FAILED = 8, 9, 13
#: the yaw-moment limitation: the high-mu front wheel (0 none yet, 1 fl, 2 fr) and its frames since
X_YAW_HIGH, X_YAW_FRAMES = 17, 18
N_STATE = 19


@kernel
def chamber_pressures_kpa(y, c) -> tuple[float, float, float, float]:
    """The chamber pressure sensors [kPa gauge] of fl, fr, rl, rr as CHAMBER_PRESSURES carries them
    (0.25 kPa, 0 to 1000): what the yaw-moment limitation reads."""
    pa = c[K.PA]
    return (
        carried_kpa((y[S.pk1] - pa) / 1e3),
        carried_kpa((y[S.pk2] - pa) / 1e3),
        carried_kpa((y[S.pk3] - pa) / 1e3),
        carried_kpa((y[S.pk4] - pa) / 1e3),
    )


@kernel(inline="always")
def carried_kpa(kpa: float) -> float:
    """A pressure [kPa] as CHAMBER_PRESSURES or PRESSURE_DEMAND carries it: 0.25 kPa, 0 to 1000."""
    return min(max(np.rint(kpa / PRESSURE_RESOLUTION_KPA), 0.0), PRESSURE_RAW_MAX) * PRESSURE_RESOLUTION_KPA


#: CHAMBER_PRESSURES' scaling: 0.25 kPa a bit, 0 to 1000 kPa (checked against the DBC by a test).
PRESSURE_RESOLUTION_KPA = 0.25
PRESSURE_RAW_MAX = 4000.0


#: The wheel-speed signals of WHEEL_SPEEDS, fl, fr, rl, rr: what an EBS reads.
SPEED_SIGNALS = ("WheelSpeedFL", "WheelSpeedFR", "WheelSpeedRL", "WheelSpeedRR")


def speed_format(db: cantools.database.can.Database | None = None) -> np.ndarray:
    """How WHEEL_SPEEDS carries a reading: [scale, offset, lowest raw, highest raw] (the DBC's; the
    four signals must agree), for :func:`as_carried`."""
    db = db or dbc.default()
    m = dbc.message(db, "WHEEL_SPEEDS")
    raws = {dbc.Raw.of(m.get_signal_by_name(n)) for n in SPEED_SIGNALS}
    if len(raws) != 1:
        raise dbc.DbcError(f"{dbc.path_of(db)}: WHEEL_SPEEDS: the wheel speeds differ in scaling or range")
    raw = raws.pop()
    return np.array([raw.scale, raw.offset, raw.low, raw.high], dtype=np.float64)


@kernel
def as_carried(kmh: float, fmt) -> float:
    """A reading [km/h] as the client decodes it from WHEEL_SPEEDS: rounded to the signal's raw
    value (half to even, as the transmitter's ``round``), clamped to its range, scaled back
    (``fmt``: :func:`speed_format`). The offline ABS reads what the ABS on the bus reads."""
    raw = np.rint((kmh - fmt[1]) / fmt[0])
    raw = min(max(raw, fmt[2]), fmt[3])
    return raw * fmt[0] + fmt[1]


@kernel
def _reset(x) -> None:
    """Forget the stop: the estimate, the learned slope, the failed sensors."""
    for i in range(x.shape[0]):
        x[i] = 0.0


@kernel
def abs_step(x, s, frame_s: float, wheel_kmh, pressure_kpa, out) -> None:
    """One frame of the reference ABS: the commands (fl, fr, rl, rr) into ``out`` for this frame's
    wheel-speed readings ``wheel_kmh`` [km/h] (and, for the yaw-moment limitation, the chamber
    pressures ``pressure_kpa`` [kPa gauge]); ``x`` its state (X_* slots), ``s`` its settings
    (ST_* slots), ``frame_s`` the frame [s]. The rules are the module's."""
    top = wheel_kmh[0]
    for i in range(1, 4):
        if wheel_kmh[i] > top:
            top = wheel_kmh[i]
    x[X_STANDING] = x[X_STANDING] + 1.0 if top <= 0.0 else 0.0
    if x[X_STANDING] * frame_s >= s[ST_REST_S]:
        _reset(x)
    w = np.empty(4)
    last = np.empty(4)
    for i in range(4):
        w[i] = positive_part(wheel_kmh[i]) * KMH
        last[i] = x[X_LAST + i] if x[X_HAS_LAST] != 0.0 else w[i]
    for i in range(4):
        if (last[i] - w[i]) / frame_s > s[ST_IMPLAUSIBLE]:
            x[X_FAILED + i] = 1.0
        x[X_LAST + i] = w[i]
    x[X_HAS_LAST] = 1.0
    fastest = 0.0
    any_good = False
    for i in range(4):
        if x[X_FAILED + i] == 0.0 and (not any_good or w[i] > fastest):
            fastest = w[i]
            any_good = True
    x[X_FRAMES] += 1.0
    if x[X_STARTED] == 0.0:
        x[X_STARTED], x[X_V_REF], x[X_DECEL] = 1.0, fastest, s[ST_MAX_DECEL]
        x[X_ANCHOR_FRAME], x[X_ANCHOR_V] = x[X_FRAMES], fastest
    if x[X_HELD] * frame_s > s[ST_STALE_S]:  # the estimate ran away: back onto the wheels
        x[X_V_REF], x[X_DECEL], x[X_HELD] = fastest, s[ST_MAX_DECEL], 0.0
        x[X_ANCHOR_FRAME], x[X_ANCHOR_V] = x[X_FRAMES], fastest
    falling = x[X_V_REF] - x[X_DECEL] * frame_s
    if fastest >= falling:  # a wheel holds the estimate up
        span_s = (x[X_FRAMES] - x[X_ANCHOR_FRAME]) * frame_s
        if span_s > s[ST_LEARN_S]:  # the wheels came back after an extrapolation: learn its slope
            seen = positive_part((x[X_ANCHOR_V] - fastest) / span_s)
            learned = s[ST_MARGIN] * seen + s[ST_MARGIN_MPS2]
            x[X_DECEL] = min(s[ST_MAX_DECEL], max(s[ST_MIN_DECEL], learned))
        x[X_ANCHOR_FRAME], x[X_ANCHOR_V] = x[X_FRAMES], fastest
        x[X_V_REF] = fastest
    else:
        x[X_V_REF] = falling
    v = x[X_V_REF]
    if v < s[ST_ACTIVE_KMH] * KMH:
        x[X_HELD] = 0.0
        for i in range(4):
            out[i] = PASS
        return
    braked = 0
    all_on = True
    for i in range(4):
        if x[X_FAILED + i] != 0.0:
            out[i] = PASS
            continue
        lam = (v - w[i]) / v
        decel = (last[i] - w[i]) / frame_s
        recovering = -decel > s[ST_REACCEL]
        if lam > s[ST_DUMP_SLIP] or decel > s[ST_DUMP_DECEL]:
            out[i] = HOLD if recovering else DUMP
        elif lam > s[ST_HOLD_SLIP] or recovering:
            out[i] = HOLD
        else:
            out[i] = PASS
        braked += 1
        all_on = all_on and out[i] != PASS
    x[X_HELD] = x[X_HELD] + 1.0 if braked > 0 and all_on else 0.0
    if s[ST_YAW_LIMIT] != 0.0:
        _limit_yaw_moment(x, s, frame_s, pressure_kpa, out)


@kernel(inline="always")
def _limit_yaw_moment(x, s, frame_s: float, pressure_kpa, out) -> None:
    """The yaw-moment limitation of split-mu (docs/model.md, Reference ABS): when one front wheel
    goes into regulation while the other still applies, that other one is on the high-mu side; its
    pressure may then be at most the low side's plus a ramp (``yaw_ramp_kpa_s`` since then): held
    within ``yaw_band_kpa`` above that, dumped beyond, its own slip's commands kept when they ask
    for less. The rear axle is select-low: both rear wheels take the command of the one that slips
    more."""
    if x[X_YAW_HIGH] == 0.0 and x[X_FAILED] == 0.0 and x[X_FAILED + 1] == 0.0:
        if out[0] != PASS and out[1] == PASS:
            x[X_YAW_HIGH], x[X_YAW_FRAMES] = 2.0, 0.0
        elif out[1] != PASS and out[0] == PASS:
            x[X_YAW_HIGH], x[X_YAW_FRAMES] = 1.0, 0.0
    if x[X_YAW_HIGH] != 0.0:
        high = int(x[X_YAW_HIGH]) - 1
        low = 1 - high
        x[X_YAW_FRAMES] += 1.0
        limit = pressure_kpa[low] + s[ST_YAW_RAMP] * x[X_YAW_FRAMES] * frame_s
        if out[high] == PASS or out[high] == HOLD:
            if pressure_kpa[high] > limit + s[ST_YAW_BAND]:
                out[high] = DUMP
            elif pressure_kpa[high] > limit:
                out[high] = HOLD
    if x[X_FAILED + 2] == 0.0 and x[X_FAILED + 3] == 0.0:
        rl, rr = out[2], out[3]
        low = DUMP if rl == DUMP or rr == DUMP else (HOLD if rl == HOLD or rr == HOLD else PASS)
        out[2] = out[3] = low


@dataclass
class ReferenceAbs:
    """The controller's state across frames; :meth:`step` once per frame of ``frame_s``. The step
    itself is compiled (:func:`abs_step`), so that the offline runner can close the loop without
    leaving compiled code (:mod:`emulator.runner.abs_loop`); this object and the bus client use
    the same function."""

    frame_s: float
    settings: AbsSettings = field(default_factory=AbsSettings)
    #: The state of :func:`abs_step` (X_* slots).
    state: np.ndarray = field(default_factory=lambda: np.zeros(N_STATE), init=False)

    def __post_init__(self) -> None:
        self._settings = self.settings.as_array()
        self._readings = np.zeros(4)
        self._pressures = np.zeros(4)
        self._out = np.zeros(4, dtype=np.int64)

    @property
    def settings_array(self) -> np.ndarray:
        return self._settings

    def reset(self) -> None:
        """Forget the stop: the estimate, the learned slope, the failed sensors."""
        self.state[:] = 0.0

    def warm_up(self) -> None:
        """Compile (or load from the cache) :meth:`step`'s code, on a scratch state. A process's first
        step would otherwise take it: 0.3 s from the cache, over 1 s cold, longer than the command
        timeout, during which a bus client's commands would stop."""
        abs_step(
            np.zeros(N_STATE),
            self._settings,
            self.frame_s,
            np.zeros(4),
            np.zeros(4),
            np.zeros(4, dtype=np.int64),
        )

    def step(
        self, wheel_kmh: tuple[float, ...], pressure_kpa: tuple[float, ...] = (0.0,) * 4
    ) -> tuple[int, int, int, int]:
        """The commands (fl, fr, rl, rr) for this frame's wheel-speed readings [km/h] and chamber
        pressures [kPa gauge] (read by the yaw-moment limitation only)."""
        self._readings[:] = wheel_kmh
        self._pressures[:] = pressure_kpa
        abs_step(self.state, self._settings, self.frame_s, self._readings, self._pressures, self._out)
        o = self._out
        return int(o[0]), int(o[1]), int(o[2]), int(o[3])


def controller(abs_: ReferenceAbs, fmt: np.ndarray | None = None):
    """The reference ABS as an offline runner's in-process client (:func:`emulator.runner.offline.stream`):
    it reads the wheel-speed sensors of the state as WHEEL_SPEEDS carries them (``fmt``, default
    the bundled DBC's: :func:`speed_format`), nothing else, and returns the next frame's inputs."""
    none = (None, None, None, None)
    fmt = speed_format() if fmt is None else fmt

    def step(y, c):
        speeds = tuple(as_carried(w, fmt) for w in wheel_speeds_kmh(y, c))
        return abs_.step(speeds, chamber_pressures_kpa(y, c)), none

    return step
