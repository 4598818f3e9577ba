"""SIGTERM and SIGINT during start-up: remembered from the first moment the command runs, never fatal there.

``emulator run`` stopped while it still imports, compiles or claims its
address exits as it would later: status 0, its summary, a complete log. The
handler is installed when the ``emulator.cli`` package is imported (the
command's first step). Commands that do not handle the signals themselves get
the default actions back once their parser is built (:func:`release`), and act
then on a signal that came meanwhile: SIGTERM ends the process as SIGTERM does,
SIGINT (Ctrl-C) raises KeyboardInterrupt there, which the command line turns
into one line and exit status 130, not a traceback through the imports.
"""

from __future__ import annotations

import os
import signal

_received: list[int] = []


def _remember(signum: int, _frame: object) -> None:
    _received.append(signum)


def install() -> None:
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, _remember)


def received() -> bool:
    """Has a SIGTERM or SIGINT come since :func:`install`?"""
    return bool(_received)


def release() -> None:
    """The default actions of SIGTERM and SIGINT again (and now, if one came meanwhile)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if signal.SIGTERM in _received:
        os.kill(os.getpid(), signal.SIGTERM)
    if signal.SIGINT in _received:
        _received.clear()
        raise KeyboardInterrupt
