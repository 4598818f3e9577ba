"""The ``emulator`` command line. Importing it remembers a SIGTERM or SIGINT from then on
(:mod:`.early_stop`), and the moment the command started (:data:`STARTED`), for its wall time."""

import time

from emulator.cli import early_stop

#: time.perf_counter() when the command line was first imported: the command's start, but for
#: the interpreter's own (tens of milliseconds).
STARTED = time.perf_counter()

early_stop.install()


def wall_time_s() -> float:
    """Seconds since the command started (:data:`STARTED`)."""
    return time.perf_counter() - STARTED
