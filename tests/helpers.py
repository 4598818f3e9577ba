"""What many test modules share: the repository's folder, the udp_multicast group, the command line.

Fixtures live in conftest.py (``db``, ``params``, ``buses``); plain helpers live here, imported as
``from helpers import ...`` (pytest puts tests/ on the path).
"""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path
from typing import Any

#: The repository's root folder (the README's, the bundled scenarios' and DBC's).
REPO = Path(__file__).resolve().parents[1]

#: The IPv4 multicast group the live tests' udp_multicast buses share (each test on a port of its own).
GROUP = "239.74.163.2"

#: ``emulator`` as this interpreter runs it.
EMULATOR = (sys.executable, "-m", "emulator")


def free_port() -> int:
    """A udp_multicast port for one test's bus: tests that run at once (pytest-xdist) do not meet."""
    return random.randint(40000, 59999)


def run_emulator(*args: str, timeout: float = 600, **kwargs: Any) -> subprocess.CompletedProcess:
    """``emulator ARGS`` run to its end in the repository, its output captured as text."""
    options: dict[str, Any] = {"capture_output": True, "text": True, "cwd": REPO, "timeout": timeout}
    return subprocess.run([*EMULATOR, *args], **(options | kwargs))


def start_emulator(*args: str, **kwargs: Any) -> subprocess.Popen:
    """``emulator ARGS`` started in the repository (the caller waits for it or stops it)."""
    options: dict[str, Any] = {"cwd": REPO, "text": True}
    return subprocess.Popen([*EMULATOR, *args], **(options | kwargs))


def udp_bus(port: int) -> list[str]:
    """The command line's options of a udp_multicast bus on :data:`GROUP` and ``port``."""
    return ["--interface", "udp_multicast", "--channel", GROUP, "--bus-kwargs", f"port={port}"]
