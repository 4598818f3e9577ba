"""The CPUs' idle-state exit latency, held low while the loop runs (Linux PM QoS, as cyclictest does).

A receiver on the same machine wakes for the emulator's frames on another CPU than the loop's,
which is still sending. If that CPU is idle in a deep state (a halted vCPU in a virtual machine
above all) it wakes only when the hardware, or the host, gets round to it. An open
``/dev/cpu_dma_latency`` holding a value asks the kernel to keep every idle CPU in states that wake
within that many microseconds; at 0 the idle loop polls. The request lasts while the file stays
open, and ends with it (or with the process).

Measured on the VM of docs/benchmarks.md ("Session 13"): a wake-up sent to the other CPU took p50
0.32-0.74 ms with the idle states alone, 0.008-0.012 ms with a request of 0. But there the polling
vCPUs cost the VM more of the host's time (steal 66-87 ticks against 11-61 in 12 s runs) and the
loop overran 4 and 17 times against 0 and 1, so it is not the default (``--cpu-dma-latency``). On
a machine of its own, as a test rig is, it is what real-time tools do by default.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

from emulator.runner import auto_spec

#: The kernel's PM QoS request for CPU wake-up latency (Documentation/power/pm_qos_interface.rst).
DEVICE = Path("/dev/cpu_dma_latency")
#: What ``auto`` asks for: idle CPUs that wake at once (they poll) [µs].
AUTO_US = 0
#: The request's format: one native 32-bit signed integer, in microseconds.
_FORMAT = "=i"
_MAX_US = 2**31 - 1


@dataclass
class LatencyRequest:
    """An open PM QoS request: every idle CPU wakes within ``us`` microseconds until ``close()``."""

    us: int
    fd: int

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


def parse(spec: str) -> int | None:
    """The microseconds ``spec`` asks for (``auto``: AUTO_US), None for ``none``; ValueError if bad."""
    value = auto_spec.parse(spec, "--cpu-dma-latency", "microseconds")
    if value is None:
        return None
    us = AUTO_US if value == auto_spec.AUTO else int(value)
    if not 0 <= us <= _MAX_US:
        raise ValueError(f"--cpu-dma-latency {us}: expected 0 to {_MAX_US} microseconds")
    return us


def request(spec: str, device: Path = DEVICE) -> LatencyRequest | None:
    """Hold the idle CPUs' exit latency: ``auto`` (0 µs where the device is writable, else nothing),
    a number of microseconds (an error if it cannot be held), or ``none``. The caller closes it."""
    us = parse(spec)
    if us is None:
        return None
    auto = spec == "auto"
    try:
        fd = os.open(device, os.O_WRONLY)
    except OSError as exc:
        if auto:
            return None
        raise ValueError(
            f"--cpu-dma-latency {us}: cannot open {device}: {exc.strerror} (it takes root, "
            "or a udev rule that gives this user the device)"
        ) from None
    try:
        os.write(fd, struct.pack(_FORMAT, us))
    except OSError as exc:
        os.close(fd)
        if auto:
            return None
        raise ValueError(f"--cpu-dma-latency {us}: cannot write {device}: {exc.strerror}") from None
    return LatencyRequest(us, fd)


def current(device: Path = DEVICE) -> int:
    """The latency the kernel keeps now [µs]: the least of all open requests (its default if none)."""
    fd = os.open(device, os.O_RDONLY)
    try:
        return struct.unpack(_FORMAT, os.read(fd, struct.calcsize(_FORMAT)))[0]
    finally:
        os.close(fd)
