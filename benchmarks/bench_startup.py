"""Start-up: what a user waits for before a command does anything, against the imports it cannot avoid.

Runs, alternated in one loop so that the machine's drift hits each alike, ``N`` times each:

- ``python -c "import numpy"`` and ``python -c "import numba"`` (the baselines);
- ``emulator --help``;
- ``emulator simulate --pedal 0:50 --duration 1`` (warm numba cache);
- ``emulator faults`` (a command that integrates nothing).

Prints each one's median wall time [s] and the ratios the goals are stated in: ``--help`` against
the numpy import (goal <= 2.5x), a warm ``simulate --duration 1`` against the numba import
(goal <= 2x). A first run compiles the model: it is run once before the timing starts.

    python benchmarks/bench_startup.py [N]
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

#: A 600 s run of bench_physics.py's 10 s cycle, sixty times over: what --csv costs through the command line.
CYCLE = "0:0,0.5:0,0.6:100,2:100,2.1:0,3:0,3.2:40,4.5:40,4.7:0,5.5:0,5.6:70,7:70,7.3:20,8:20,8.1:0,10:0"
SIMULATE_CYCLE = [
    sys.executable,
    "-m",
    "emulator",
    "simulate",
    "--duration",
    "600",
    "--pedal",
    ",".join(
        f"{float(t) + 10 * k:g}:{v}" for k in range(60) for t, v in (p.split(":") for p in CYCLE.split(","))
    ),
]

CASES = {
    "import numpy": [sys.executable, "-c", "import numpy"],
    "import numba": [sys.executable, "-c", "import numba"],
    "emulator --help": [sys.executable, "-m", "emulator", "--help"],
    "emulator faults": [sys.executable, "-m", "emulator", "faults"],
    "simulate --duration 1": [
        sys.executable,
        "-m",
        "emulator",
        "simulate",
        "--pedal",
        "0:50",
        "--duration",
        "1",
    ],
    "simulate 600 s cycle": SIMULATE_CYCLE,
    "simulate 600 s cycle --csv": [
        *SIMULATE_CYCLE,
        "--csv",
        str(Path(tempfile.gettempdir()) / "bench_startup.csv"),
    ],
}


def _wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=REPO)
    return time.perf_counter() - t0


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    _wall(CASES["simulate --duration 1"])  # compiles on a cold cache; warm from here on
    times: dict[str, list[float]] = {name: [] for name in CASES}
    for _ in range(n):
        for name, cmd in CASES.items():
            times[name].append(_wall(cmd))
    median = {name: statistics.median(t) for name, t in times.items()}
    for name, m in median.items():
        print(
            f"{name:24s} median {m:6.3f} s  (min {min(times[name]):.3f}, max {max(times[name]):.3f}, n={n})"
        )
    help_ratio = median["emulator --help"] / median["import numpy"]
    print(f"--help / import numpy:            {help_ratio:.2f}x (goal <= 2.5x)")
    print(
        f"simulate --duration 1 / numba:    {median['simulate --duration 1'] / median['import numba']:.2f}x"
        " (goal <= 2x)"
    )
    run = median["simulate 600 s cycle"] - median["simulate --duration 1"]
    csv = median["simulate 600 s cycle --csv"] - median["simulate 600 s cycle"]
    print(
        f"--csv through the command line: {csv:.3f} s more for 600 s simulated, "
        f"{csv / run:.2f}x the run's own"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
