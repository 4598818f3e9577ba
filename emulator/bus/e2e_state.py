"""The E2E receive state machine: when the data of a protected message may be used.

In the spirit of AUTOSAR E2E (profiles 1 and 2, and the E2E state machine
E2E_SM), one instance per protected message (BRAKE_DEMAND, EMULATOR_CONTROL,
and any later command message). Each received frame is first checked by its
receiver (source address, DLC, CRC, value range); the machine then judges
its alive counter against the last counter it saw (the *reference*):

========================  ==================  =========================================
counter step              check               AUTOSAR profile status
========================  ==================  =========================================
1                         ``OK``              E2E_P_OK
2 .. max_delta            ``OK_SOME_LOST``    E2E_P_OK (OkSomeLost); step - 1 frames lost
0                         ``REPEATED``        E2E_P_REPEATED
> max_delta               ``WRONG_SEQUENCE``  E2E_P_WRONGSEQUENCE: the sync is lost
frame failed DLC/CRC/...  ``ERROR``           E2E_P_ERROR; the reference stays
========================  ==================  =========================================

States (:class:`Phase`)::

             first frame                      run >= N
    NODATA ──────────────► SYNC ─────────────────────────► VALID
                            ▲ ▲                             │
                            │ └─ timeout (no data used ─────┤
                            │    for timeout_frames)        │
                            └── jump > max_delta, or more ──┘
                                than max_errors errors among
                                the last window frames

- A *run* counts the in-sequence frames (steps 1..max_delta) since the
  reference was set: the frame that sets it (the first frame, or the frame
  after a jump) is in sequence with nothing, so it does not count. Data is
  used again only once the run reaches N (``resync``); N = 0 uses the
  reference frame at once, for sporadic messages. A repeated counter or a
  failed frame ends the run (the reference stays); a jump sets a new
  reference. A run also ends when no in-sequence frame came for
  ``timeout_frames``. A stuck counter therefore never brings data back.
- In VALID, in-sequence frames are used; a repeated or failed frame is
  rejected (the last good data stays) and counts as an error in the window.
  The window holds the checks of the last ``window`` frames received.
- Time is the pipeline's frame index: the machine has no clock.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from enum import IntEnum, StrEnum
from typing import NamedTuple

from emulator.bus.e2e import COUNTER_MODULUS


class Check(StrEnum):
    """The verdict on one received frame."""

    OK = "ok"
    OK_SOME_LOST = "ok_some_lost"
    REPEATED = "repeated"
    WRONG_SEQUENCE = "wrong_sequence"
    ERROR = "error"
    #: In sequence, but the run since the last (re)start is still shorter than N: not used yet.
    SYNC = "sync"


class Phase(IntEnum):
    NODATA = 0  # no frame with a counter seen yet
    SYNC = 1  # a reference is held; waiting for N consecutive in-sequence frames (AUTOSAR INIT/INVALID)
    VALID = 2  # data in use


@dataclass(frozen=True)
class E2EConfig:
    """The machine's parameters (AUTOSAR's names in brackets)."""

    #: N: in-sequence frames after the reference needed before data is used again after start,
    #: timeout or lost sync. 0: the frame that sets the reference is used at once (sporadic messages).
    resync: int = 2
    #: Largest counter step still in sequence [MaxDeltaCounter]; steps 2..max_delta are lost frames.
    max_delta: int = 3
    #: Frames over which errors are counted in VALID [WindowSizeValid].
    window: int = 10
    #: Errors allowed in the window before the sync is lost [MaxErrorStateValid].
    max_errors: int = 2
    #: No data used for longer than this many frames is a timeout; None: never (sporadic messages).
    timeout_frames: int | None = 10

    def __post_init__(self) -> None:
        if self.resync < 0:
            raise ValueError(f"E2E resync count {self.resync}: must be 0 or more")
        if not 1 <= self.max_delta < COUNTER_MODULUS - 1:
            raise ValueError(f"E2E max delta {self.max_delta}: must be 1 to {COUNTER_MODULUS - 2}")
        if self.window < 1:
            raise ValueError(f"E2E window {self.window}: must be at least 1 frame")
        if not 0 <= self.max_errors < self.window:
            raise ValueError(f"E2E max errors {self.max_errors}: must be 0 to {self.window - 1} (the window)")
        if self.timeout_frames is not None and self.timeout_frames < 1:
            raise ValueError(f"E2E timeout {self.timeout_frames} frames: must be at least 1")


class Verdict(NamedTuple):
    """What the machine made of one frame: the counter check, and whether its data is used."""

    check: Check
    used: bool


@dataclass
class E2EReceiver:
    """The state of one protected message's receive side."""

    config: E2EConfig = field(default_factory=E2EConfig)
    phase: Phase = Phase.NODATA
    reference: int | None = None
    #: In-sequence frames since the reference was set or the run last ended.
    run: int = 0
    #: Frame index of the last frame whose data was used (None: never).
    last_used: int | None = None
    #: Frame index of the last in-sequence frame (a run ends when it grows old).
    last_in_sequence: int | None = None
    lost: int = 0  # frames the counter steps say were lost
    sync_losses: int = 0  # VALID -> SYNC by a jump or too many errors
    timeouts: int = 0  # VALID -> SYNC by a timeout
    _errors: deque[bool] = field(init=False)

    def __post_init__(self) -> None:
        self._errors = deque(maxlen=self.config.window)

    def _stale(self, since: int | None, frame: int) -> bool:
        limit = self.config.timeout_frames
        return limit is not None and since is not None and frame - since > limit

    def expire(self, frame: int) -> None:
        """Apply the timeouts as of frame index ``frame`` (idempotent; :meth:`receive` calls it too)."""
        if self.phase is Phase.VALID and self._stale(self.last_used, frame):
            self.phase, self.run = Phase.SYNC, 0
            self.timeouts += 1
        elif self.phase is Phase.SYNC and self.run and self._stale(self.last_in_sequence, frame):
            self.run = 0

    def error(self, frame: int) -> Verdict:
        """A frame that failed its receiver's checks (DLC, CRC, range): never used, the reference stays."""
        self.expire(frame)
        self._fault()
        return Verdict(Check.ERROR, False)

    def receive(self, frame: int, counter: int) -> Verdict:
        """Judge a frame that passed its receiver's checks, with alive counter ``counter``."""
        self.expire(frame)
        if self.reference is None:
            return self._new_reference(frame, counter, Check.SYNC)
        step = (counter - self.reference) % COUNTER_MODULUS
        if step == 0:
            self._fault()
            return Verdict(Check.REPEATED, False)
        if step > self.config.max_delta:
            if self.phase is Phase.VALID:
                self.sync_losses += 1
            return self._new_reference(frame, counter, Check.WRONG_SEQUENCE)
        self.lost += step - 1
        self.reference, self.last_in_sequence = counter, frame
        check = Check.OK if step == 1 else Check.OK_SOME_LOST
        if self.phase is Phase.VALID:
            self._count(False)
            self.last_used = frame
            return Verdict(check, True)
        self.run += 1
        return self._enter_valid(frame, check)

    def _new_reference(self, frame: int, counter: int, check: Check) -> Verdict:
        """A frame with no usable predecessor: it sets the reference, and a run of 0 begins."""
        self.phase = Phase.SYNC
        self.reference, self.last_in_sequence, self.run = counter, frame, 0
        return self._enter_valid(frame, check)

    def _enter_valid(self, frame: int, check: Check) -> Verdict:
        if self.run < self.config.resync:
            return Verdict(check if check is Check.WRONG_SEQUENCE else Check.SYNC, False)
        self.phase, self.last_used = Phase.VALID, frame
        self._errors.clear()
        return Verdict(check, True)

    def _fault(self) -> None:
        """A repeated or failed frame: an error in VALID's window; outside VALID it ends the run."""
        if self.phase is Phase.VALID:
            self._count(True)
        else:
            self.run = 0

    def _count(self, error: bool) -> None:
        self._errors.append(error)
        if error and sum(self._errors) > self.config.max_errors:
            self.phase, self.run = Phase.SYNC, 0
            self.sync_losses += 1

    def in_use(self, frame: int) -> bool:
        """Is the last good data to be used over frame index ``frame``?"""
        self.expire(frame)
        return self.phase is Phase.VALID

    def age_frames(self, frame: int) -> int | None:
        """Frames since data was last used (None: never)."""
        return None if self.last_used is None else frame - self.last_used
