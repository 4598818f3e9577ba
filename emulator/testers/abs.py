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

from dataclasses import dataclass, field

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


@dataclass
class ReferenceAbs:
    """The controller's state across frames; :meth:`step` once per frame of ``frame_s``."""

    frame_s: float
    settings: AbsSettings = field(default_factory=AbsSettings)
    v_ref_mps: float | None = None
    last_mps: list[float] | None = None
    failed: list[bool] = field(default_factory=lambda: [False] * 4)
    #: The slope the estimate falls at when no wheel holds it up [m/s^2] ...
    decel_mps2: float | None = None
    #: ... and the last frame (index, estimate) at which a wheel did.
    anchor: tuple[int, float] = (0, 0.0)
    frames: int = 0
    #: Frames in a row with every wheel reading 0.
    standing: int = 0
    #: Frames in a row with every wheel held or dumped.
    held: int = 0

    def reset(self) -> None:
        """Forget the stop: the estimate, the learned slope, the failed sensors."""
        self.v_ref_mps = self.last_mps = self.decel_mps2 = None
        self.failed = [False] * 4
        self.anchor, self.frames, self.standing, self.held = (0, 0.0), 0, 0, 0

    def step(self, wheel_kmh: tuple[float, ...]) -> tuple[int, int, int, int]:
        """The commands (fl, fr, rl, rr) for this frame's wheel-speed readings [km/h]."""
        s = self.settings
        self.standing = self.standing + 1 if max(wheel_kmh) <= 0.0 else 0
        if self.standing * self.frame_s >= s.rest_s:
            self.reset()
        w = [max(0.0, x) * KMH for x in wheel_kmh]
        last = self.last_mps or w
        for i in range(4):
            if (last[i] - w[i]) / self.frame_s > s.implausible_mps2:
                self.failed[i] = True
        self.last_mps = w
        good = [w[i] for i in range(4) if not self.failed[i]]
        fastest = max(good) if good else 0.0
        self.frames += 1
        if self.v_ref_mps is None or self.decel_mps2 is None:
            self.v_ref_mps, self.decel_mps2 = fastest, s.max_decel_mps2
            self.anchor = (self.frames, fastest)
        if self.held * self.frame_s > s.stale_s:  # the estimate ran away: back onto the wheels
            self.v_ref_mps, self.decel_mps2, self.held = fastest, s.max_decel_mps2, 0
            self.anchor = (self.frames, fastest)
        falling = self.v_ref_mps - self.decel_mps2 * self.frame_s
        if fastest >= falling:  # a wheel holds the estimate up
            span_s = (self.frames - self.anchor[0]) * self.frame_s
            if span_s > s.learn_after_s:  # the wheels came back after an extrapolation: learn its slope
                seen = max(0.0, (self.anchor[1] - fastest) / span_s)
                learned = s.decel_margin * seen + s.decel_margin_mps2
                self.decel_mps2 = min(s.max_decel_mps2, max(s.min_decel_mps2, learned))
            self.anchor = (self.frames, fastest)
            self.v_ref_mps = fastest
        else:
            self.v_ref_mps = falling
        v = self.v_ref_mps
        if v < s.active_above_kmh * KMH:
            self.held = 0
            return PASS, PASS, PASS, PASS
        out = []
        for i in range(4):
            if self.failed[i]:
                out.append(PASS)
                continue
            lam = (v - w[i]) / v
            decel = (last[i] - w[i]) / self.frame_s
            recovering = -decel > s.reaccel_mps2
            if lam > s.dump_slip or decel > s.dump_decel_mps2:
                out.append(HOLD if recovering else DUMP)
            elif lam > s.hold_slip or recovering:
                out.append(HOLD)
            else:
                out.append(PASS)
        braked = [out[i] for i in range(4) if not self.failed[i]]
        self.held = self.held + 1 if braked and all(c != PASS for c in braked) else 0
        return out[0], out[1], out[2], out[3]


def controller(abs_: ReferenceAbs):
    """The reference ABS as an offline runner's in-process client (:func:`emulator.runner.offline.stream`):
    it reads the wheel-speed sensors of the state, nothing else, and returns the next frame's inputs."""
    from emulator.bus.sensors import wheel_speeds_kmh

    none = (None, None, None, None)

    def step(y, c):
        return abs_.step(wheel_speeds_kmh(y, c)), none

    return step
