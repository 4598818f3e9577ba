"""Campaigns: the matrix expands into cases, validated up front; local processes and a Dask
cluster of its own processes give the same verdicts."""

from __future__ import annotations

import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import distributed
import pytest
from helpers import EMULATOR, REPO, free_port

from emulator.scenario.campaign import load_campaign, run_dask, run_local, verdict_table
from emulator.scenario.document import ScenarioError
from emulator.scenario.loader import load_scenario

SMALL = """\
name: small
scenarios:
  - {scenarios}/fmvss121_actuation.yaml
  - {scenarios}/chamber_leak.yaml
matrix:
  parameters:
    long_pipe_m: [5, 10]
  faults:
    - none
    - {{id: leak-rl, kind: leak, at: pk3, diameter_mm: 6, start: 0.4}}
"""


def _campaign(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "c.yaml"
    path.write_text(text.format(scenarios=REPO / "scenarios"))
    return path


def test_the_matrix_expands_into_named_cases(tmp_path):
    c = load_campaign(_campaign(tmp_path, SMALL))
    assert [case.name for case in c.cases] == [
        f"{s}[long_pipe_m={m},fault={f}]"
        for s in ("fmvss121-actuation", "chamber-leak")
        for m in (5, 10)
        for f in ("none", "leak-rl")
    ]
    scn = c.cases[3].scenario()
    assert scn.params.si("pipes.pipe9_length") == pytest.approx(10.0)
    assert [f.id for f in scn.faults] == ["leak-rl"]


def test_a_bad_case_is_refused_before_anything_runs(tmp_path):
    text = SMALL.replace("long_pipe_m: [5, 10]", "long_pipe_m: [5, 12]")
    case = r"campaign case fmvss121-actuation\[long_pipe_m=12,fault=none\]: .*pipes.pipe5_length"
    with pytest.raises(ScenarioError, match=case):
        load_campaign(_campaign(tmp_path, text))
    missing = r"c.yaml:4: scenarios\[1\]: 'nowhere.yaml': no such scenario file"
    with pytest.raises(ScenarioError, match=missing):
        load_campaign(_campaign(tmp_path, SMALL.replace("{scenarios}/chamber_leak.yaml", "nowhere.yaml")))


@pytest.fixture(scope="module")
def local_results(tmp_path_factory):
    c = load_campaign(_campaign(tmp_path_factory.mktemp("c"), SMALL))
    return c, run_local(c.cases, workers=2)


def test_local_run_judges_every_case(local_results):
    c, results = local_results
    assert [r.scenario.name for r in results] == [case.name for case in c.cases]
    leak = {r.scenario.name: r for r in results}["chamber-leak[long_pipe_m=5,fault=leak-rl]"]
    # the extra 6 mm leak from 0.4 s: S4 no longer holds its usual pressure
    assert not {v.id: v for v in leak.verdicts}["s4-holds"].passed


def _wait_for_port(port: int, proc: subprocess.Popen, seconds: float = 60.0) -> None:
    import socket

    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        assert proc.poll() is None, "the Dask scheduler ended"
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"no Dask scheduler on port {port}")


def test_a_real_dask_cluster_gives_the_same_verdicts(local_results, tmp_path):
    """A scheduler and a worker as processes of their own, started in another folder, as a cluster is:
    the cases reach them self-contained (no scenario file is read there)."""
    c, local = local_results
    port = free_port()
    dask = Path(sys.executable).with_name("dask")
    far = tmp_path / "elsewhere"
    far.mkdir()
    scheduler = subprocess.Popen(
        [str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
        cwd=far,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = None
    try:
        _wait_for_port(port, scheduler)
        worker = subprocess.Popen(
            [
                str(dask),
                "worker",
                f"tcp://127.0.0.1:{port}",
                "--nworkers",
                "2",
                "--nthreads",
                "1",
                "--no-dashboard",
            ],
            cwd=far,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        with distributed.Client(f"tcp://127.0.0.1:{port}", timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            on_dask = run_dask(c.cases, client)
    finally:
        for proc in (worker, scheduler):
            if proc is not None:
                proc.terminate()
                proc.wait(timeout=60)
    assert verdict_table(on_dask) == verdict_table(local)


def test_a_worker_with_other_sources_is_refused(local_results):
    from dataclasses import replace

    from emulator.scenario.campaign import jobs, run_case

    job = replace(jobs(local_results[0].cases[:1])[0], sources="0.0.9+000000000000")
    with pytest.raises(RuntimeError, match=r"runs emulator 0\.1\.0\+\w+, the client 0\.0\.9"):
        run_case(job)


def test_campaign_cli_table_junit_and_exit_status(tmp_path):
    path = _campaign(tmp_path, SMALL)
    result = subprocess.run(
        [
            *EMULATOR,
            "campaign",
            str(path),
            "--junit",
            str(tmp_path / "c.xml"),
            "--workers",
            "2",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )
    assert result.returncode == 1  # the extra leak breaks chamber-leak's s4-holds
    assert "campaign small: 8 case(s) on 2 local worker(s)" in result.stdout
    assert "FAIL     chamber-leak[long_pipe_m=5,fault=leak-rl]/s4-holds" in result.stdout
    root = ET.parse(tmp_path / "c.xml").getroot()
    assert root.get("name") == "small" and len(root.findall("./testsuite")) == 8


def test_campaign_out_writes_each_cases_outputs_and_a_junit(tmp_path):
    path = _campaign(tmp_path, SMALL.replace("[5, 10]", "[5, 7.5]"))  # 7.5: a dot in the names
    out = tmp_path / "out"
    result = subprocess.run(
        [
            *EMULATOR,
            "campaign",
            str(path),
            "--workers",
            "2",
            "--out",
            str(out),
            "--no-plot",
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=600,
    )
    # before: the names were cut at the dot, so two cases wrote each 7.5 case's files (6 of 8 written)
    assert result.returncode == 1
    assert f"wrote 17 file(s) in {out}/: the outputs of 8 case(s) and junit.xml" in result.stdout
    assert len(list(out.iterdir())) == 17
    root = ET.parse(out / "junit.xml").getroot()
    names = [s.get("name") for s in root.findall("./testsuite")]
    assert len(names) == 8
    for name in names:  # one CSV with a row per frame and one candump log per case
        rows = (out / f"{name}.csv").read_text().splitlines()
        scenario = "fmvss121_actuation" if name.startswith("fmvss121") else "chamber_leak"
        duration = load_scenario(REPO / "scenarios" / f"{scenario}.yaml").duration_s
        assert len(rows) == round(duration / 0.01) + 2  # the header and rows 0..N
        assert (out / f"{name}.log").stat().st_size > 0
        assert not (out / f"{name}.png").exists()


def test_a_bad_fault_of_the_campaign_names_the_campaign_file_and_line(tmp_path):
    camp = tmp_path / "camp.yaml"
    camp.write_text(
        f"name: bad\nscenarios: [{REPO / 'scenarios' / 'chamber_leak.yaml'}]\nmatrix:\n"
        "  faults:\n    - none\n    - {kind: leak, at: pk7, diameter_mm: 2}\n"
    )
    with pytest.raises(ScenarioError) as info:
        load_campaign(camp)
    assert f"{camp}:6: matrix.faults[1].at: 'pk7': expected one of" in str(info.value)


def test_a_bad_parameter_of_the_campaign_names_the_campaign_file_and_line(tmp_path):
    """Before: a typo in the matrix was reported at the bundled scenario's line."""
    camp = tmp_path / "camp.yaml"
    camp.write_text(
        f"name: bad\nscenarios: [{REPO / 'scenarios' / 'chamber_leak.yaml'}]\nmatrix:\n"
        "  parameters:\n    long_pipes_m: [5, 10]\n"
    )
    with pytest.raises(ScenarioError) as info:
        load_campaign(camp)
    assert f"{camp}:5: matrix.parameters.long_pipes_m: unknown parameter 'long_pipes_m'" in str(info.value)
    assert "chamber_leak.yaml" not in str(info.value).split(": ", 1)[1]


def test_an_absolute_glob_of_scenarios_is_taken_and_one_that_matches_nothing_is_named(tmp_path):
    """Before: an absolute glob gave "Non-relative patterns are unsupported", no file, line or key."""
    camp = tmp_path / "camp.yaml"
    camp.write_text(f"name: g\nscenarios:\n  - {REPO / 'scenarios'}/stop_*abs.yaml\n")
    files = {c.file.name for c in load_campaign(camp).cases}
    assert files == {p.name for p in (REPO / "scenarios").glob("stop_*abs.yaml")} and len(files) >= 3
    camp.write_text(f"name: g\nscenarios:\n  - {tmp_path}/nothing/*.yaml\n")
    with pytest.raises(ScenarioError) as info:
        load_campaign(camp)
    assert str(info.value) == f"{camp}:3: scenarios[0]: '{tmp_path}/nothing/*.yaml': no such scenario file"


def test_the_documented_campaign_is_the_bundled_one_and_says_it_fails_by_design():
    import yaml

    doc = (REPO / "docs" / "scenarios.md").read_text()
    section = doc.split("The bundled `campaigns/pipes_and_leak.yaml`, as it is:")[1]
    block = section.split("```yaml")[1].split("```")[0]
    shown = yaml.safe_load(block)
    bundled = yaml.safe_load((REPO / "campaigns" / "pipes_and_leak.yaml").read_text())
    assert {k: shown[k] for k in ("name", "scenarios", "matrix")} == {
        k: bundled[k] for k in ("name", "scenarios", "matrix")
    }
    c = load_campaign(REPO / "campaigns" / "pipes_and_leak.yaml")
    results = run_local(c.cases, workers=2)
    failed = sum(not v.passed for r in results for v in r.verdicts)
    assert failed == 4 and "four fail" in doc and "It exits 1, by design" in doc
