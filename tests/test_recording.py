"""A scenario's recording in fixed memory (emulator/output/spill.py, emulator/scenario/record.py): rows and
frames spill to a temporary file in chunks, and what is read back, judged and written is the same as from
memory; runs longer than an hour are accepted, and refused up front where the disk would not hold them."""

from __future__ import annotations

import pickle
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from helpers import REPO

from emulator.bus import dbc
from emulator.cli.main import main
from emulator.output import spill
from emulator.scenario import record, report
from emulator.scenario.loader import MAX_DURATION_S, load_scenario
from emulator.scenario.record import Recording
from emulator.scenario.runner import run_offline
from emulator.scenario.timeline import FRAME_S

DTYPE = np.dtype([("t", "f8"), ("v", "f8", (3,)), ("data", "V8")])


def _row(i: int) -> tuple:
    return (i * 0.01, [i, -i, 0.5 * i], bytes([i % 256]) * (i % 9))


def test_a_spill_table_reads_back_what_was_appended_across_its_chunks():
    table = spill.SpillTable(DTYPE, chunk_rows=7)
    for i in range(50):
        table.append(_row(i))
    table.replace_last(_row(1000))
    whole = table.array()
    expected = np.array([_row(i) for i in range(49)] + [_row(1000)], dtype=DTYPE)
    assert table._file is not None and len(whole) == 50  # spilled
    assert np.array_equal(whole, expected)
    again = pickle.loads(pickle.dumps(table))
    assert np.array_equal(again.array(), expected)
    table.clear()
    assert len(table) == 0 and len(table.array()) == 0
    table.append(_row(3))
    assert np.array_equal(table.array(), np.array([_row(3)], dtype=DTYPE))
    with pytest.raises(IndexError, match="was read"):
        table.replace_last(_row(4))  # the row went to the file
    small = spill.SpillTable(DTYPE, chunk_rows=100)
    small.append(_row(1))
    small.array()
    assert small._file is None  # a short table never touches the disk


def _outputs(tmp_path: Path, name: str) -> dict[str, bytes]:
    out = tmp_path / name
    scenarios = sorted((REPO / "scenarios").glob("*.yaml"))
    picked = [
        p
        for p in scenarios
        if p.stem
        in ("chamber_leak", "corrupted_crc", "rear_sensor_stuck", "silent_ecu", "stop_wet_unloaded_abs")
    ]
    assert len(picked) == 5, "the bundled scenarios chosen here are gone"
    files = {}
    for path in picked:
        result = run_offline(load_scenario(path))
        assert result.recording.n_rows > 64
        report.write_outputs(result, out, plot=False)
        files[f"{path.stem}.verdicts"] = repr(result.verdicts).encode()
    files |= {p.name: p.read_bytes() for p in out.iterdir()}
    return files


def test_a_recording_spilled_in_small_chunks_gives_the_same_files_and_verdicts(tmp_path, monkeypatch):
    in_memory = _outputs(tmp_path, "memory")
    monkeypatch.setattr(spill, "CHUNK_ROWS", 64)  # every recording now spills many times
    spilled = _outputs(tmp_path, "spilled")
    assert in_memory.keys() == spilled.keys() and len(in_memory) == 15
    for name, data in in_memory.items():
        assert spilled[name] == data, name


LONG = """\
name: soak
description: a long run at a constant pedal
duration_s: {duration}
demand: {{breakpoints: "0:0,1:40"}}
expect:
  - {{id: held, kind: within, signal: pk1_kpa, min: 100, during: [2, {duration}]}}
  - {{id: rate, kind: frame_rate, message: CHAMBER_PRESSURES, min_hz: 99, max_hz: 101}}
"""


def _peak_traced_bytes(tmp_path: Path, duration: float) -> int:
    """The peak of the memory Python allocated (tracemalloc, numpy's arrays included) while the soak
    scenario of ``duration`` [s] ran and its CSV and log were written."""
    path = tmp_path / f"soak_{duration:g}.yaml"
    path.write_text(LONG.format(duration=duration))
    scn = load_scenario(path)
    out = tmp_path / f"out{duration:g}"
    tracemalloc.start()
    try:
        result = run_offline(scn)
        report.write_outputs(result, out, plot=False)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert result.passed
    assert (out / "soak.csv").read_text().count("\n") == round(duration / FRAME_S) + 2  # header and rows
    return peak


@pytest.mark.soak
def test_memory_does_not_grow_with_the_duration_of_a_scenario(tmp_path, monkeypatch):
    """Four times the run, the same peak: the recording spills its rows and frames, and every reader
    (the CSV, the log, the columns of the verdicts, the vehicle's blocks) takes them a chunk at a time.
    The chunks are cut to 256 rows here, so that a run of seconds spans many of them; the bound they
    set is the same for a week's run (before the recording spilled, each 10 ms row took ~5 kB)."""
    for module, name in (
        (spill, "CHUNK_ROWS"),
        (record, "CSV_CHUNK_ROWS"),
        (record, "COLUMN_CHUNK_ROWS"),
        (record, "ROW_BLOCK_ROWS"),
    ):
        monkeypatch.setattr(module, name, 256)
    _peak_traced_bytes(tmp_path, 3.0)  # first calls' one-off allocations (caches, imports) out of the way
    short, long = _peak_traced_bytes(tmp_path, 10.0), _peak_traced_bytes(tmp_path, 40.0)
    kept_whole = (40.0 - 10.0) / FRAME_S * record.bytes_per_row(dbc.load(), FRAME_S)  # at the least
    assert long - short < 0.1 * kept_whole, (short, long, kept_whole)


def test_a_scenario_may_run_longer_than_an_hour_and_up_to_a_week(tmp_path):
    for duration, ok in ((7200.0, True), (MAX_DURATION_S, True), (MAX_DURATION_S + 1, False)):
        path = tmp_path / "long.yaml"
        path.write_text(LONG.format(duration=duration))
        if ok:
            assert load_scenario(path).duration_s == duration
        else:
            with pytest.raises(ValueError, match=f"<= {MAX_DURATION_S} s"):
                load_scenario(path)


def test_a_run_the_disk_would_not_hold_is_refused_before_it_starts(tmp_path, monkeypatch, capsys):
    path = tmp_path / "week.yaml"
    path.write_text(LONG.format(duration=MAX_DURATION_S))
    spill_bytes, out_bytes = report.disk_needed(MAX_DURATION_S, dbc.load(), FRAME_S)
    rows = round(MAX_DURATION_S / FRAME_S) + 1
    assert spill_bytes > rows * 800 and out_bytes > rows * 1000  # rows, ~9 frames each, CSV and log
    free = {"free": 10 * 1e9}

    class Usage:
        def __init__(self, folder) -> None:
            self.free = free["free"]

    monkeypatch.setattr("shutil.disk_usage", Usage)
    assert main(["scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"week.yaml: duration_s {MAX_DURATION_S} records about {spill_bytes / 1e9:.1f} GB in" in err
    assert "which has 10.0 GB free: a shorter duration_s, or TMPDIR on a larger disk" in err
    assert not (tmp_path / "out").exists()
    free["free"] = spill_bytes + 1  # the recording fits, the outputs do not
    assert main(["scenario", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "--no-csv and --no-log, or --out on a larger disk" in capsys.readouterr().err


def test_no_csv_and_no_log_write_neither(tmp_path):
    path = tmp_path / "short.yaml"
    path.write_text(LONG.format(duration=3.0))
    out = tmp_path / "out"
    assert main(["scenario", str(path), "--out", str(out), "--no-csv", "--no-log"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["soak.png"]


def test_a_long_trace_is_drawn_thinned_with_every_spike_kept():
    n = 1_000_003
    t = np.arange(n) * FRAME_S
    v = np.sin(t / 50.0)
    v[123_457] = 9.0  # one frame's spike
    v[777_777] = -9.0
    v[500_000:500_010] = np.nan
    tt, vv = report.thinned(t, v)
    assert len(vv) <= report.PLOT_POINTS + 1
    assert 9.0 in vv and -9.0 in vv
    assert np.all(np.diff(tt) > 0) and tt[-1] == t[-1]
    bucket_s = -(-n // (report.PLOT_POINTS // 2)) * FRAME_S
    steps = np.abs(np.diff(vv))
    assert np.nanmax(steps[steps < 1]) <= 1.01 * bucket_s / 50.0  # the sine still traced, a bucket a step
    short = np.arange(10.0)
    assert report.thinned(short, short)[1] is short


def test_recordings_refuse_frames_that_go_back_in_time():
    rec = Recording(FRAME_S, dbc.load())
    msg = __import__("can").Message(arbitration_id=1, data=b"\x01", is_extended_id=True)
    rec.frames(0.02, [msg])
    with pytest.raises(ValueError, match=r"frames at 0\.01 s after frames at 0\.02 s"):
        rec.frames(0.01, [msg])


def test_the_disk_check_adds_up_the_outputs_of_every_scenario_of_the_run(tmp_path, monkeypatch, capsys):
    paths = []
    for name in ("first", "second"):
        paths.append(tmp_path / f"{name}.yaml")
        paths[-1].write_text(LONG.format(duration=86400.0).replace("name: soak", f"name: {name}"))
    spill_bytes, out_bytes = report.disk_needed(86400.0, dbc.load(), FRAME_S)

    class Usage:  # room for the recording and for one scenario's outputs, not two
        def __init__(self, folder) -> None:
            self.free = max(spill_bytes, out_bytes) * 1.5

    monkeypatch.setattr("shutil.disk_usage", Usage)
    assert main(["scenario", *map(str, paths), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    both_gb = 2 * out_bytes / 1e9
    assert f"second.yaml: duration_s 86400 and the files before it write about {both_gb:.1f} GB" in err
    assert not (tmp_path / "out").exists()  # refused before the first ran


VEHICLE_SOAK = """\
name: r13-soak
description: the R13 stop, then standing for the rest of a long run
duration_s: 600
vehicle: {set: truck-4x2-loaded, road: dry, v0_kmh: 80}
demand: {breakpoints: "0:0,0.1:0,0.1:100"}
expect:
  - {id: distance, kind: stops_within, max: 61.2}
  - {id: mfdd, kind: mfdd_at_least, min: 5.0}
  - {id: no-lock, kind: no_wheel_locked, above_kmh: 1, longer_than_s: 0}
  - {id: slip, kind: slip_within, max: 0.5, above_kmh: 15}
"""


@pytest.mark.soak
def test_the_vehicle_verdicts_of_a_long_run_read_its_rows_a_block_at_a_time(tmp_path):
    """Judging a long vehicle run takes memory for a block of rows, not for the run: before, the verdicts
    copied the whole state table (and its slips) into memory, 156 MB an hour of simulated time."""
    import tracemalloc

    from emulator.model.states import N_STATES
    from emulator.scenario.verdicts import judge

    path = tmp_path / "r13_soak.yaml"
    path.write_text(VEHICLE_SOAK)
    scn = load_scenario(path)
    result = run_offline(scn)
    rec = result.recording
    assert [v.passed for v in result.verdicts] == [True] * 4
    whole_states_mb = rec.n_rows * N_STATES * 8 / 1e6  # one copy of the run's states
    tracemalloc.start()
    try:
        again = judge(scn, rec)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert again == result.verdicts
    assert peak / 1e6 < 0.5 * whole_states_mb, (peak / 1e6, whole_states_mb)
