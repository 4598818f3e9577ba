"""The PM QoS request that keeps idle CPUs quick to wake while the loop runs (``--cpu-dma-latency``)."""

from __future__ import annotations

import os
import struct
import subprocess
import time

import pytest
from helpers import EMULATOR

from emulator.cli.main import main
from emulator.runner import idle_latency

WRITABLE = idle_latency.DEVICE.exists() and os.access(idle_latency.DEVICE, os.W_OK)
needs_device = pytest.mark.skipif(not WRITABLE, reason=f"{idle_latency.DEVICE} is not writable here (root)")


def test_none_asks_nothing():
    assert idle_latency.request("none") is None


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("fast", "--cpu-dma-latency 'fast': expected auto, none or microseconds"),
        ("-1", "--cpu-dma-latency -1: expected 0 to"),
        (str(2**31), f"--cpu-dma-latency {2**31}: expected 0 to"),
    ],
)
def test_bad_values_are_refused_by_name(spec, message):
    with pytest.raises(ValueError, match="^" + message.replace("(", r"\(")):
        idle_latency.request(spec)


def test_a_request_is_one_native_int_of_microseconds_held_open(tmp_path):
    device = tmp_path / "cpu_dma_latency"
    device.write_bytes(b"")
    req = idle_latency.request("125", device)
    assert req is not None and req.us == 125
    assert device.read_bytes() == struct.pack("=i", 125)
    fd = req.fd
    os.fstat(fd)  # still open: the kernel holds the request while it is
    req.close()
    with pytest.raises(OSError):
        os.fstat(fd)
    req.close()  # twice is harmless


def test_auto_without_the_device_asks_nothing_and_a_number_says_why(tmp_path):
    missing = tmp_path / "no_such_device"
    assert idle_latency.request("auto", missing) is None
    with pytest.raises(ValueError, match=f"--cpu-dma-latency 7: cannot open {missing}: No such file"):
        idle_latency.request("7", missing)


@needs_device
def test_the_kernel_keeps_the_least_request_while_it_is_open():
    before = idle_latency.current()
    if before <= 3:
        pytest.skip(f"another process already holds the latency at {before} µs")
    req = idle_latency.request("3")
    try:
        assert idle_latency.current() == 3
    finally:
        req.close()
    assert idle_latency.current() == before


def test_the_cli_refuses_a_bad_value_in_one_line_before_it_pins_or_raises_the_priority(capsys):
    policy, cpus = os.sched_getscheduler(0), os.sched_getaffinity(0)
    assert main(["run", "--interface", "virtual", "--duration", "0.1", "--cpu-dma-latency", "soon"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --cpu-dma-latency 'soon'") and "Traceback" not in err
    assert (os.sched_getscheduler(0), os.sched_getaffinity(0)) == (policy, cpus)


@pytest.mark.realtime
@needs_device
def test_emulator_run_holds_its_request_while_it_runs_and_not_after():
    before = idle_latency.current()
    ask = 4
    if before <= ask:
        pytest.skip(f"another process already holds the latency at {before} µs")
    cmd = [
        *EMULATOR,
        "run",
        "--interface",
        "virtual",
        "--duration",
        "30",
        "--cpu-dma-latency",
        str(ask),
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    try:
        banner = proc.stdout.readline()
        assert f"idle CPUs wake within {ask} µs" in banner
        assert idle_latency.current() == ask
    finally:
        proc.terminate()
        proc.communicate(timeout=60)
    assert proc.returncode == 0
    deadline = time.monotonic() + 5
    while idle_latency.current() != before and time.monotonic() < deadline:
        time.sleep(0.05)
    assert idle_latency.current() == before
