"""How long a run may be: the one cap for scenarios and for the command line's ``--duration``."""

from __future__ import annotations

import math

#: The longest run [s]: a week of soak (EMULATOR_STATUS' SimTime saturates after 7.7 days). A
#: scenario's recording and simulate's CSV are written as they go, so memory does not limit it;
#: the disk does, and `emulator scenario` checks it before running.
MAX_DURATION_S = 7 * 86400


def check_duration(seconds: float, option: str = "--duration") -> float:
    """``seconds`` if it is a positive number of at most MAX_DURATION_S, else ValueError naming ``option``."""
    if not (math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"{option} {seconds:g}: must be a positive number of seconds")
    if seconds > MAX_DURATION_S:
        raise ValueError(
            f"{option} {seconds:g}: at most {MAX_DURATION_S} s (one week), the cap scenarios have too"
        )
    return seconds
