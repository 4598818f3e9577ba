"""Sensor faults: they act on the readings of the sensor stage (the sensors seam).

A reading is a physical value in the sensor's unit (gauge kPa for pressures,
mm for strokes). A fault either changes the value or replaces it by one of
the J1939 indications of :class:`Indication`, which the transmitter encodes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from emulator.bus.indication import Indication


@dataclass
class Stuck:
    """Reads ``value`` (None: the reading at the fault's start) whatever the model does."""

    value: float | None = None
    _held: float | None = field(default=None, init=False)

    def apply(self, reading: float, t_s: float, start_s: float) -> float | Indication:
        if self.value is not None:
            return self.value
        if self._held is None:
            self._held = reading
        return self._held


@dataclass
class Offset:
    offset: float

    def apply(self, reading: float, t_s: float, start_s: float) -> float | Indication:
        return reading + self.offset


@dataclass
class Gain:
    gain: float

    def apply(self, reading: float, t_s: float, start_s: float) -> float | Indication:
        return reading * self.gain


@dataclass
class Noise:
    """Gaussian noise of standard deviation ``sigma``, from a generator seeded with ``seed``."""

    sigma: float
    seed: int = 0
    _rng: np.random.Generator = field(init=False)

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def apply(self, reading: float, t_s: float, start_s: float) -> float | Indication:
        return reading + float(self._rng.normal(0.0, self.sigma))


@dataclass
class Drift:
    """Adds ``rate`` per second since the fault's start."""

    rate: float

    def apply(self, reading: float, t_s: float, start_s: float) -> float | Indication:
        return reading + self.rate * (t_s - start_s)


@dataclass
class Zero:
    """Reads 0: a wheel-speed sensor whose signal is lost (no teeth counted)."""

    def apply(self, reading: float, t_s: float, start_s: float) -> float | Indication:
        return 0.0


class Dropout:
    def apply(self, reading: float, t_s: float, start_s: float) -> float | Indication:
        return Indication.NOT_AVAILABLE


@dataclass
class OutOfRange:
    def apply(self, reading: float, t_s: float, start_s: float) -> float | Indication:
        return Indication.OUT_OF_RANGE


@dataclass
class ErrorIndicator:
    def apply(self, reading: float, t_s: float, start_s: float) -> float | Indication:
        return Indication.ERROR
