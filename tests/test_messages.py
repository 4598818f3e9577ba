"""What the tool says: no Python internals in the catalogue, errors that name their file, a summary
table that cuts nothing off."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest
from helpers import REPO

from emulator.bus import dbc
from emulator.scenario import report
from emulator.scenario.verdicts import Outcome, Verdict


def _emulator(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "emulator", *args], capture_output=True, text=True, cwd=REPO, timeout=300
    )


def test_the_fault_catalogue_reads_as_a_user_types():
    out = _emulator("faults").stdout
    assert "None" not in out
    assert not re.search(r"\d\.\d+e\+\d", out), "a bound printed in exponent form"
    assert "frame_id: an integer from 0 to 0x1fffffff" in out
    assert "default: the reading at the fault's start" in out


def test_a_dbc_without_a_message_is_named(tmp_path):
    bad = tmp_path / "bad.dbc"
    bad.write_text(dbc.DEFAULT_DBC.read_text().replace("BRAKE_DEMAND", "BRAKE_DEMAND_X"))
    r = _emulator("run", "--interface", "virtual", "--duration", "0.1", "--dbc", str(bad))
    assert r.returncode == 2 and r.stderr.strip() == f"error: {bad}: the DBC has no message BRAKE_DEMAND"


def test_the_summary_table_cuts_nothing_off():
    long = ", ".join(f"bus.CHAMBER_PRESSURES.Pressure{w} {1000.25 + k:.6g}" for k, w in enumerate("ABCDEFGH"))
    verdict = Verdict("s", "e", "within", False, long, "[, 1000] during 2-3 s")
    outcome = Outcome(scenario=type("S", (), {"duration_s": 1.0})(), wall_s=0.1, verdicts=[verdict])
    text = report.table([outcome])
    assert "…" not in text
    for k, w in enumerate("ABCDEFGH"):  # every value whole, on one line or another
        assert f"bus.CHAMBER_PRESSURES.Pressure{w} {1000.25 + k:.6g}" in text, text


@pytest.mark.parametrize("args", [["scenario", "scenarios/chamber_leak.yaml", "-i", "virtual"]])
def test_bus_options_without_live_are_refused(args):
    r = _emulator(*args)
    assert r.returncode == 2 and "--live" in r.stderr and "bus options" in r.stderr


@pytest.mark.parametrize("command", ["scenario", "campaign"])
def test_a_refused_file_still_gets_its_junit_report(tmp_path, command):
    import xml.etree.ElementTree as ET

    bad = tmp_path / "bad.yaml"
    bad.write_text("name: bad\nduration_s: -1\n")
    report_path = tmp_path / "r.xml"
    r = _emulator(command, str(bad), "--junit", str(report_path))
    assert r.returncode == 2
    error = ET.parse(report_path).getroot().find(".//testcase/error")
    assert error is not None and error.get("message") == r.stderr.strip().removeprefix("error: ")
