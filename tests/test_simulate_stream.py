"""``emulator simulate`` over long runs: memory that does not grow with the duration, the CSV
written as the rows come (equal to the whole trace's), and figures in the format their suffix names."""

from __future__ import annotations

import subprocess
import sys
import tracemalloc

import numpy as np
import pytest
from helpers import EMULATOR, REPO

from emulator.cli.main import main
from emulator.model.states import N_STATES
from emulator.output import csv_trace
from emulator.runner.offline import default_frame_s, simulate, stream

PEDAL = "0:0,0.5:0,0.7:60,2:60,2.2:0"


def _peak_traced_bytes(tmp_path, duration: float) -> int:
    """The peak of the memory Python allocated (tracemalloc, numpy's arrays included) while
    ``emulator simulate`` ran ``duration`` [s] in process and wrote its CSV."""
    csv = tmp_path / f"{duration:g}.csv"
    tracemalloc.start()
    try:
        assert main(["simulate", "--pedal", PEDAL, "--duration", f"{duration:g}", "--csv", str(csv)]) == 0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert csv.read_bytes().count(b"\n") == round(duration / default_frame_s()) + 2  # header and every row
    return peak


@pytest.mark.soak
def test_memory_does_not_grow_with_the_duration(tmp_path, capsys):
    """Ten times the run, the same peak: the trace is made and written a chunk of CHUNK_FRAMES at a time."""
    _peak_traced_bytes(tmp_path, 3.0)  # first calls' one-off allocations (caches, imports) out of the way
    short, long = _peak_traced_bytes(tmp_path, 20.0), _peak_traced_bytes(tmp_path, 200.0)
    # A whole trace would hold every row's states (and its pedal travel) as float64.
    whole_trace = (200.0 - 20.0) / default_frame_s() * (N_STATES + 1) * 8
    assert long - short < 0.05 * whole_trace, (short, long, whole_trace)


def test_streamed_chunks_equal_the_whole_trace(params, tmp_path):
    rows = np.r_[np.zeros(50), np.full(200, 0.012), np.zeros(101)]
    whole = simulate(params, rows)
    chunks = list(stream(params, lambda a, b: rows[a:b], len(rows) - 1, chunk_frames=37))
    assert [c.first_row for c in chunks] == [*range(0, 350, 37), 350]
    assert np.array_equal(np.concatenate([c.y for c in chunks]), whole.y)
    csv_trace.write(whole, tmp_path / "whole.csv")
    with csv_trace.CsvTrace(tmp_path / "chunks.csv") as out:
        for c in chunks:
            out.write(c)
    assert (tmp_path / "whole.csv").read_bytes() == (tmp_path / "chunks.csv").read_bytes()


@pytest.mark.parametrize(
    ("suffix", "magic"),
    [(".jpg", b"\xff\xd8\xff"), (".png", b"\x89PNG"), (".svg", b"<?xml"), (".pdf", b"%PDF")],
)
def test_plot_in_the_format_of_its_suffix(tmp_path, suffix, magic):
    out = tmp_path / f"fig{suffix}"
    cmd = [sys.executable, "-m", "emulator", "simulate", "--pedal", PEDAL, "--duration", "3"]
    cmd += ["--plot", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes().startswith(magic)


@pytest.mark.parametrize("name", ["fig", "fig.gif"])
def test_plot_suffix_refused_before_the_run(tmp_path, name):
    r = subprocess.run(
        [
            *EMULATOR,
            "simulate",
            "--pedal",
            PEDAL,
            "--duration",
            "3",
            "--csv",
            str(tmp_path / "x.csv"),
            "--plot",
            str(tmp_path / name),
        ],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=300,
    )
    assert r.returncode == 2
    assert r.stderr.startswith("error: --plot") and "expected one of .png" in r.stderr
    assert not (tmp_path / "x.csv").exists()  # nothing ran
