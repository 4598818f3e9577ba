"""``emulator simulate`` over long runs: memory that does not grow with the duration, the CSV
written as the rows come (equal to the whole trace's), and figures in the format their suffix names."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from emulator.output import csv_trace
from emulator.runner.offline import simulate, stream

REPO = Path(__file__).resolve().parents[1]
PEDAL = "0:0,0.5:0,0.7:60,2:60,2.2:0"


def _peak_rss_mb(*args: str) -> float:
    """Peak RSS [MB] of one `emulator simulate` in a child (measured by a grandchild-free wrapper)."""
    code = (
        "import resource, subprocess, sys; r = subprocess.run(sys.argv[1:]); "
        "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss); sys.exit(r.returncode)"
    )
    cmd = [sys.executable, "-c", code, sys.executable, "-m", "emulator", "simulate", "--pedal", PEDAL, *args]
    out = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=600)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1]) / 1024


def test_memory_does_not_grow_with_the_duration(tmp_path):
    short = _peak_rss_mb("--duration", "60", "--csv", str(tmp_path / "a.csv"))
    long = _peak_rss_mb("--duration", "1800", "--csv", str(tmp_path / "b.csv"))
    # A whole trace of 1800 s would hold 180001 rows x 36 states x 8 B = 52 MB more than one of 60 s.
    whole_trace_mb = (180_001 - 6_001) * 36 * 8 / 2**20
    assert long - short < 0.2 * whole_trace_mb, (short, long)
    assert (tmp_path / "b.csv").read_bytes().count(b"\n") == 180_002  # header and every row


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


@pytest.mark.parametrize(("suffix", "magic"), [(".jpg", b"\xff\xd8\xff"), (".png", b"\x89PNG"),
                                               (".svg", b"<?xml"), (".pdf", b"%PDF")])  # fmt: skip
def test_plot_in_the_format_of_its_suffix(tmp_path, suffix, magic):
    out = tmp_path / f"fig{suffix}"
    cmd = [sys.executable, "-m", "emulator", "simulate", "--pedal", PEDAL, "--duration", "3"]
    cmd += ["--plot", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=300)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes().startswith(magic)


@pytest.mark.parametrize("name", ["fig", "fig.gif"])
def test_plot_suffix_refused_before_the_run(tmp_path, name):
    r = subprocess.run([sys.executable, "-m", "emulator", "simulate", "--pedal", PEDAL, "--duration", "3",
                        "--csv", str(tmp_path / "x.csv"), "--plot", str(tmp_path / name)],
                       capture_output=True, text=True, cwd=REPO, timeout=300)  # fmt: skip
    assert r.returncode == 2
    assert r.stderr.startswith("error: --plot") and "expected one of .png" in r.stderr
    assert not (tmp_path / "x.csv").exists()  # nothing ran
