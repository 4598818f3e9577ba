"""Why a frame reached the receiver late: one bench_live.py run under the kernel's scheduler trace.

Statistics of many noisy runs could not settle issue 12's defect 19 (the emulator's frames reach a
receiver later than send_periodic's): this asks the kernel instead, frame by frame. It records the
scheduler's switches and wake-ups (ftrace, on the monotonic clock that time.perf_counter reads) over
one run of ``bench_live.py``, then splits each late frame's lag, from the kernel's stamp at the
receiver's socket to ``recv()`` returning it, into:
  - wake: from the stamp to the receiver's wake-up (softirq, and a vCPU the host did not run);
  - each process that held the receiver's CPU from its wake-up until it ran (the emulator, the
    demand driver, send_periodic's process, the bench itself, or another);
  - receiver: from its switch-in to recv() returning (its own Python, slower while the other CPU is
    busy, and any preemption or stall of its vCPU after it ran).
A receiver moved to another CPU before it ran is counted against the CPU it was woken on.
It prints, for CHAMBER_PRESSURES and send_periodic's frame, how many frames were later than the
threshold, by their largest part, and the parts summed over them. Needs root and tracefs.

    sudo python benchmarks/trace_receiver.py [--late-ms 0.3] -- --seconds 15 --periodic-phase-ms 5
"""

from __future__ import annotations

import argparse
import bisect
import itertools
import json
import re
import subprocess
import sys
import tempfile
from collections import Counter, defaultdict
from pathlib import Path

TRACEFS = Path("/sys/kernel/tracing")
EVENTS = ("sched/sched_switch", "sched/sched_wakeup")
BUFFER_KB = 200_000  # per CPU: a 15 s run writes about 30 MB
#: A wake-up this long before the socket's stamp still belongs to the frame (the two clocks are read
#: a few microseconds apart).
STAMP_SLACK_S = 20e-6
LINE = re.compile(r"^\s*.+?-(\d+)\s+(?:\(\s*[\d-]+\)\s+)?\[(\d+)\]\s+\S+\s+([\d.]+): (\w+): (.*)$")
BENCH = Path(__file__).with_name("bench_live.py")


def _write(name: str, value: str) -> None:
    (TRACEFS / name).write_text(value)


def record(bench_args: list[str], dump: Path) -> tuple[str, dict[int, int]]:
    """The scheduler trace over one bench_live.py run (which writes its stamps to ``dump``), and the
    process of each thread in it."""
    if not (TRACEFS / "trace").exists():
        subprocess.run(["mount", "-t", "tracefs", "nodev", str(TRACEFS)], check=True)
    _write("tracing_on", "0")
    _write("trace", "")
    _write("trace_clock", "mono")
    _write("buffer_size_kb", str(BUFFER_KB))
    _write("options/record-tgid", "1")
    for event in EVENTS:
        _write(f"events/{event}/enable", "1")
    try:
        _write("tracing_on", "1")
        subprocess.run([sys.executable, str(BENCH), *bench_args, "--dump", str(dump)], check=True)
        _write("tracing_on", "0")
        return (TRACEFS / "trace").read_text(), _tgids()
    finally:
        _write("tracing_on", "0")
        for event in EVENTS:
            _write(f"events/{event}/enable", "0")
        _write("options/record-tgid", "0")
        _write("trace", "")


def _tgids() -> dict[int, int]:
    """Thread id -> process id, from the trace's saved map (threads of the helpers included)."""
    out = {}
    path = TRACEFS / "saved_tgids"
    for line in path.read_text().splitlines() if path.exists() else ():
        tid, tgid = line.split()
        out[int(tid)] = int(tgid)
    return out


def attribute(trace: str, stamps: dict, tgid: dict[int, int], late_s: float) -> None:
    """Print where the late frames' lags went (see the module's docstring)."""
    roles = {int(pid): role for pid, role in stamps["roles"].items()}
    receiver = next(pid for pid, role in roles.items() if role == "receiver")
    switches: dict[int, list[tuple[float, int]]] = defaultdict(list)  # cpu -> (t, next tid)
    wakeups: list[tuple[float, int]] = []  # the receiver's: (t, cpu)
    for line in trace.splitlines():
        m = LINE.match(line)
        if not m:
            continue
        t, cpu, event, rest = float(m.group(3)), int(m.group(2)), m.group(4), m.group(5)
        if event == "sched_switch":
            switches[cpu].append((t, int(re.search(r"next_pid=(\d+)", rest).group(1))))
        elif event == "sched_wakeup" and f" pid={receiver} " in rest:
            wakeups.append((t, int(re.search(r"target_cpu=(\d+)", rest).group(1))))
    times = {cpu: [s[0] for s in v] for cpu, v in switches.items()}
    wake_t = [w[0] for w in wakeups]

    def who(tid: int) -> str:
        if tid == 0:
            return "idle"
        return roles.get(tgid.get(tid, tid), "other")

    for key, label in (("chamber", "CHAMBER_PRESSURES"), ("static", "send_periodic's frame")):
        by_cause: Counter[str] = Counter()
        summed: Counter[str] = Counter()
        late = [(t, lag) for t, lag in zip(stamps[key], stamps[f"{key}_lag"], strict=True) if lag > late_s]
        for returned, lag in late:
            stamp = returned - lag
            i = bisect.bisect_left(wake_t, stamp - STAMP_SLACK_S)
            if i == len(wakeups) or wake_t[i] > returned:
                by_cause["receiver already awake"] += 1
                continue
            woken, cpu = wakeups[i]
            parts: Counter[str] = Counter({"wake": woken - stamp})
            j = bisect.bisect_right(times[cpu], woken) - 1
            current, since, ran = (switches[cpu][j][1] if j >= 0 else 0), woken, returned
            for t, nxt in itertools.islice(switches[cpu], j + 1, None):
                if t > returned:
                    break
                parts[who(current)] += t - since
                current, since = nxt, t
                if nxt == receiver:
                    ran = t
                    break
            parts["receiver"] += returned - ran
            by_cause[max(parts, key=parts.__getitem__)] += 1
            summed.update(parts)
        print(
            f"{label}: {len(late)} of {len(stamps[key])} frames later than {late_s * 1e3:g} ms at the "
            "receiver; by their largest part:"
        )
        for cause, n in by_cause.most_common():
            print(f"  {n:5d}  {cause}")
        if summed:
            parts = ", ".join(f"{c} {v * 1e3:.1f} ms" for c, v in summed.most_common())
            print(f"  summed over them: {parts}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--late-ms", type=float, default=0.3, help="a frame later than this is explained")
    ap.add_argument("bench_args", nargs="*", help="bench_live.py's arguments (after --)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        dump = Path(tmp) / "stamps.json"
        trace, tgids = record(args.bench_args, dump)
        stamps = json.loads(dump.read_text())
    attribute(trace, stamps, tgids, args.late_ms / 1e3)


if __name__ == "__main__":
    main()
