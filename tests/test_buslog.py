"""The live run's bus log: every writer by suffix, MF4 read back, candump as the default, whole or absent."""

from __future__ import annotations

import itertools
import subprocess
from pathlib import Path

import can
import pytest
from helpers import EMULATOR, REPO

from emulator.bus import dbc, e2e, j1939
from emulator.bus.j1939.network import PGN_ADDRESS_CLAIMED
from emulator.cli.bus_args import log_channel
from emulator.cli.main import build_parser
from emulator.output.buslog import BusLog, BusLogError

DB = dbc.load()


def _run(log: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [
        *EMULATOR,
        "run",
        "--interface",
        "virtual",
        "--channel",
        "logtest",
        "--duration",
        "0.5",
        "--log",
        str(log),
        *extra,
    ]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=120)


def _check(frames: list[can.Message]) -> None:
    assert j1939.pgn(frames[0].arbitration_id) == PGN_ADDRESS_CLAIMED  # the claim comes first
    chambers = j1939.pgn(DB.get_message_by_name("CHAMBER_PRESSURES").frame_id)
    cp = [m for m in frames if j1939.pgn(m.arbitration_id) == chambers]
    assert len(cp) == 50  # 0.5 s of 10 ms frames
    assert all(e2e.crc_ok(bytes(m.data)) for m in cp)
    counters = [DB.decode_message("CHAMBER_PRESSURES", bytes(m.data))["Counter"] for m in cp]
    assert all((b - a) % 16 == 1 for a, b in itertools.pairwise(counters))


@pytest.mark.realtime
@pytest.mark.parametrize("suffix", [".mf4", ".log", ".blf", ".asc"])
def test_each_writer_reads_back(tmp_path, suffix):
    log = tmp_path / "sub" / f"run{suffix}"
    r = _run(log)
    assert r.returncode == 0, r.stdout + r.stderr
    frames = list(can.LogReader(log))
    _check(frames)
    assert not list(log.parent.glob(".*.part*"))  # the temporary file took the name


@pytest.mark.parametrize("suffix", [".log", ".asc", ".blf", ".trc", ".mf4"])
@pytest.mark.parametrize("channel", ["239.74.163.2", "vcan0", "bench123456789"])
def test_sent_and_received_frames_are_on_one_channel(tmp_path, suffix, channel):
    """The bus names a received frame's channel, a sent frame has none: the numbered formats put them
    on two channels (ASC 1 and 3 for 239.74.163.2), and BLF could not write a name's number above 65534."""
    log = BusLog(tmp_path / f"run{suffix}", channel=channel)
    log(can.Message(arbitration_id=0x18FEF180, data=bytes(8), is_rx=False))
    log(can.Message(arbitration_id=0x0CFF100B, data=bytes(8), channel=channel))
    log.close()
    frames = list(can.LogReader(tmp_path / f"run{suffix}"))
    assert [m.arbitration_id for m in frames] == [0x18FEF180, 0x0CFF100B]
    assert frames[0].channel == frames[1].channel


@pytest.mark.realtime
def test_no_suffix_is_candump_with_the_channel_used(tmp_path):
    log = tmp_path / "mylog"
    r = _run(log)
    assert r.returncode == 0, r.stdout + r.stderr
    first = log.read_text().splitlines()[0]
    assert first.split()[1] == "logtest"  # candump -L: (time) channel id#data
    _check(list(can.CanutilsLogReader(log)))


@pytest.mark.realtime
def test_a_run_given_no_channel_logs_under_the_bus_it_opened(tmp_path):
    """`run --log` without -c: the channel is the default's, resolved before the log opens (it once
    stopped with an AttributeError traceback, the channel not yet resolved)."""
    log = tmp_path / "run.log"
    cmd = [
        *EMULATOR,
        "run",
        "--interface",
        "virtual",
        "--duration",
        "0.5",
        "--log",
        str(log),
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert {line.split()[1] for line in log.read_text().splitlines()} == {"virtual"}  # a bus with no channel
    assert r.stdout.startswith("emulator on virtual: ")  # the banner names it so too (not "virtual None")
    _check(list(can.CanutilsLogReader(log)))


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ([], "vcan0"),  # the emulator's default bus
        (["--interface", "virtual"], "virtual"),
        (["--interface", "udp_multicast", "--channel", "239.74.163.2"], "239.74.163.2"),
        (["--interface", "udp_multicast"], can.interfaces.udp_multicast.UdpMulticastBus.DEFAULT_GROUP_IPv6),
    ],
    ids=["default", "virtual", "udp_multicast", "udp_multicast's own group"],
)
def test_the_log_names_the_bus_the_options_open(options, name, monkeypatch):
    for variable in ("CAN_INTERFACE", "CAN_CHANNEL", "CAN_CONFIG"):  # python-can's, which would win
        monkeypatch.delenv(variable, raising=False)
    assert log_channel(build_parser().parse_args(["run", *options])) == name


def test_bad_log_paths_are_refused_naming_the_option(tmp_path):
    with pytest.raises(BusLogError, match=r"--log .*x\.pcap: unknown log format '\.pcap'"):
        BusLog(tmp_path / "x.pcap", channel="vcan0")
    (tmp_path / "file").write_text("")
    with pytest.raises(BusLogError, match=r"--log .*cannot create the folder"):
        BusLog(tmp_path / "file" / "x.log", channel="vcan0")
    r = _run(tmp_path / "x.pcap", "--interface", "udp_multicast", "--channel", "239.74.163.2")
    assert r.returncode == 2 and "unknown log format" in r.stderr
    assert "not properly shut down" not in r.stderr  # the log is checked before the bus is opened


def test_a_bad_channel_says_one_thing():
    r = subprocess.run(
        [
            *EMULATOR,
            "run",
            "--interface",
            "udp_multicast",
            "--channel",
            "not-a-group",
            "--duration",
            "0.1",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
    )
    assert r.returncode == 2
    assert r.stderr.startswith("error: cannot open udp_multicast bus not-a-group")
    assert "not properly shut down" not in r.stderr and r.stderr.count("\n") == 1
