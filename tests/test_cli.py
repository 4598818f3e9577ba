"""``emulator simulate`` end to end, as a user runs it: files, columns, rows, errors."""

from __future__ import annotations

import csv
import io
import subprocess
import sys

import numpy as np
import pytest
from helpers import run_emulator

from emulator.cli.main import main
from emulator.model.states import PRESSURES

CHECK = "0:0,0.1:0,0.15:100,2:100,2.05:0"


def _read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def test_simulate_writes_the_csv_and_the_plot(tmp_path, capsys):
    out, png = tmp_path / "out.csv", tmp_path / "out.png"
    code = main(["simulate", "--pedal", CHECK, "--duration", "3.5", "--csv", str(out), "--plot", str(png)])
    assert code == 0
    header, data = _read(out)
    assert header[0] == "t_s"
    for s in PRESSURES:
        assert f"{s.name}_kpa" in header
    for name in ("x1_mm", "x2_mm", "x3_mm", "x4_mm", "y1_mm", "y2_mm", "yh_mm"):
        assert name in header
    assert len(data) == 351
    assert np.array_equal(data[:, 0], np.round(np.arange(351) * 0.01, 9))
    col = {name: data[:, i] for i, name in enumerate(header)}
    assert col["yh_mm"][15] == pytest.approx(20.0) and col["yh_mm"][12] == pytest.approx(8.0)
    # the pedal beside the plunger it moves: 100 % is yh_full (20 mm)
    assert header.index("pedal_pct") == header.index("yh_mm") + 1
    assert np.allclose(col["pedal_pct"], col["yh_mm"] / 20.0 * 100.0, atol=1e-6)
    assert col["pedal_pct"][15] == pytest.approx(100.0) and col["pedal_pct"][12] == pytest.approx(40.0)
    assert col["pk1_kpa"][0] == 0.0 and col["pz1_kpa"][0] == pytest.approx(800.0)
    assert col["pk1_kpa"].max() > 700 and col["pk3_kpa"].max() > 700
    assert col["pk1_kpa"][-1] < 5 and col["pk3_kpa"][-1] < 5
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out
    assert not list(tmp_path.glob(".*.part"))  # no temporary file left behind


def test_plunger_input_equals_the_same_pedal_input(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    main(["simulate", "--pedal", "0:0,0.1:50", "--duration", "0.5", "--csv", str(a)])
    main(["simulate", "--plunger-mm", "0:0,0.1:10", "--duration", "0.5", "--csv", str(b)])
    assert a.read_text() == b.read_text()


def test_overrides_change_the_result(tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    main(["simulate", "--pedal", "0:100", "--duration", "0.3", "--csv", str(a)])
    main(
        [
            "simulate",
            "--pedal",
            "0:100",
            "--duration",
            "0.3",
            "--csv",
            str(b),
            "--supply-kpa",
            "600",
        ]
    )
    ha, da = _read(a)
    _, db = _read(b)
    assert da[0, ha.index("pz1_kpa")] == pytest.approx(800.0)
    assert db[0, ha.index("pz1_kpa")] == pytest.approx(600.0)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (
            ["--pedal", "0:0,1:120", "--duration", "1"],
            "--pedal: breakpoint 2 '1:120': 120 % is outside 0 to 100 %",
        ),
        (["--pedal", "0:0", "--duration", "1", "--long-pipe-m", "12"], "pipes.pipe5_length = 12 m"),
        (["--pedal", "0:0", "--duration", "1", "--supply-kpa", "1300"], "supply.p_s = 1300 kPa"),
        (["--pedal", "0:0", "--duration", "1", "--param", "c1=-3"], "brake_valve.c1 = -3 N/m"),
        (["--pedal", "0:0", "--duration", "1", "--param", "nope=1"], "unknown parameter 'nope'"),
        (["--pedal", "0:0", "--duration", "0.015"], "not a whole number of 10.0 ms frames"),
        (["--pedal", "0:0", "--duration", "-1"], "--duration -1: must be a positive"),
        (["--pedal", "0:0", "--duration", "1e12"], "--duration 1e+12: at most 604800 s (one week)"),
        (["--pedal", "0:0", "--duration", "nan"], "--duration nan: must be a positive"),
    ],
)
def test_bad_input_is_one_clear_line_and_exit_2(args, message):
    proc = subprocess.run(
        [sys.executable, "-m", "emulator", "simulate", *args], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: ") and message in proc.stderr
    assert "Traceback" not in proc.stderr


def test_long_pipe_accepted_with_force(tmp_path):
    out = tmp_path / "o.csv"
    assert (
        main(
            [
                "simulate",
                "--pedal",
                "0:0",
                "--duration",
                "0.1",
                "--long-pipe-m",
                "12",
                "--force",
                "--csv",
                str(out),
            ]
        )
        == 0
    )


def test_output_files_get_ordinary_permissions(tmp_path):
    import os

    out = tmp_path / "perm.csv"
    main(["simulate", "--pedal", "0:0", "--duration", "0.02", "--csv", str(out)])
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask


def test_demand_frames_for_cansend_decode_as_a_valid_sequence(capsys):
    from emulator.bus import dbc
    from emulator.bus.demand import DemandReceiver, Reason

    assert main(["demand", "--pedal", "37.5"]) == 0
    lines = capsys.readouterr().out.split()
    assert len(lines) == 16
    import can

    db = dbc.load()
    rx = DemandReceiver(db)
    verdicts = []
    for n, line in enumerate(lines * 2):  # wraps from counter 15 to 0
        ident, data = line.split("#")
        msg = can.Message(arbitration_id=int(ident, 16), is_extended_id=True, data=bytes.fromhex(data))
        verdicts.append(rx.receive(msg, n))
    resync = rx.config.e2e_resync  # the reference frame and N in sequence, then every frame used
    assert verdicts == [Reason.SYNC] * resync + [None] * (32 - resync)
    assert rx.pedal_pct(32) == pytest.approx(37.5)


@pytest.mark.parametrize("option", ["--yield-us", "--spin-us"])
@pytest.mark.parametrize("value", ["-1", "5001"])
def test_yield_and_spin_are_bounded(option, value, capsys):
    assert main(["run", "--interface", "virtual", "--duration", "0.1", option, value]) == 2
    assert f"{option} {value}: expected 0 to 5000" in capsys.readouterr().err


def test_a_first_run_says_it_is_compiling_and_a_warm_one_does_not(tmp_path, monkeypatch, capsys):
    from emulator import kernel

    assert kernel.compiled_model_cached()  # the suite compiled it into the cache (conftest)
    args = ["simulate", "--pedal", CHECK, "--duration", "0.05", "--csv", str(tmp_path / "a.csv")]
    assert main(args) == 0
    assert "compiling" not in capsys.readouterr().err
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "empty"))  # as on a fresh machine
    assert not kernel.compiled_model_cached()
    assert main(args) == 0  # (this process has the model compiled already)
    err = capsys.readouterr().err
    assert err.startswith("compiling the model for this machine") and str(tmp_path / "empty") in err


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_progress_bar_is_for_a_terminal_only():
    from emulator.output import progress

    with progress.bar(range(3), file=io.StringIO()) as off, progress.bar(range(3), file=_Terminal()) as on:
        assert off.disable and not on.disable


def _simulate_stderr(monkeypatch, stderr: io.StringIO) -> str:
    """``emulator simulate`` in process with the bar's delay at 0 (it would show at once), its
    standard error ``stderr``: what the bar wrote there."""
    from emulator.cli.main import main
    from emulator.output import progress

    monkeypatch.setattr(progress, "DELAY_S", 0.0)
    monkeypatch.setattr(sys, "stderr", stderr)
    assert main(["simulate", "--pedal", "0:50", "--duration", "2"]) == 0
    return stderr.getvalue()


def test_a_run_into_a_pipe_writes_no_progress_updates(monkeypatch, capsys):
    """A CI log or a pipe gets none of the bar's carriage-return updates (before: 2.7 kB of them for a
    120 s run), however long the run: here the bar would show from the first frame on a terminal."""
    assert "\r" in _simulate_stderr(monkeypatch, _Terminal())  # the bar is there to be seen ...
    assert _simulate_stderr(monkeypatch, io.StringIO()) == ""  # ... and not into a pipe


def test_a_long_run_says_how_long_it_will_take_into_a_pipe_too(monkeypatch, capsys):
    """Before, --duration 1e12 ran silently for as long as one let it; a run accepted (up to a week)
    says its speed and wall time once it has run a while (here: at once), on a terminal or not."""
    from emulator.cli.main import main
    from emulator.output import progress

    monkeypatch.setattr(progress, "ESTIMATE_AFTER_S", 0.0)
    monkeypatch.setattr(progress, "ESTIMATE_ABOVE_S", 0.0)
    assert main(["simulate", "--pedal", "0:50", "--duration", "3"]) == 0
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("simulate: 3 s of simulated time at about ")
    assert lines[0].endswith("of wall time")


def test_output_paths_that_cannot_be_written_are_refused_naming_the_option(tmp_path):
    """Before: a raw OS error ("[Errno 21] Is a directory: '../.sim.qxt93qj3.part' -> '../sim'",
    the temporary name leaking) after the run. Now, before it, the option and the path."""
    afile = tmp_path / "afile"
    afile.write_text("")
    run = ["--pedal", "0:0", "--duration", "0.1"]
    cases = [
        (["simulate", *run, "--csv", str(tmp_path)], f"--csv {tmp_path}: is a folder"),
        (["simulate", *run, "--csv", str(afile / "x.csv")], f"--csv {afile / 'x.csv'}: {afile} is a file"),
        (["simulate", *run, "--plot", str(afile / "a.png")], f"--plot {afile / 'a.png'}: {afile} is a file"),
        (["scenario", "scenarios/chamber_leak.yaml", "--out", str(afile)], f"--out {afile}: is a file"),
        (["scenario", "scenarios/chamber_leak.yaml", "--junit", str(tmp_path)], f"--junit {tmp_path}: is a"),
        (["campaign", "campaigns/pipes_and_leak.yaml", "--out", str(afile)], f"--out {afile}: is a file"),
    ]
    for args, message in cases:
        proc = run_emulator(*args, timeout=120)
        assert proc.returncode == 2, (args, proc.stderr)
        assert proc.stderr.startswith(f"error: {message}") and proc.stderr.count("\n") == 1, args
        assert ".part" not in proc.stderr and "Errno" not in proc.stderr
    assert not list(tmp_path.glob(".*part*"))
