"""The files and the summary of scenario runs: trace CSV, candump log, PNG, JUnit XML, table.

Every file is written whole or not at all (:func:`emulator.output.files.atomic_write`).
The ``.log`` is in candump -L format with simulated time as the timestamp, so
``canplayer``, ``cantools decode`` and python-can read it.
"""

from __future__ import annotations

import csv
import textwrap
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from functools import partial
from pathlib import Path

import numpy as np

from emulator.model.coefficients import KV, vehicle_slot
from emulator.model.states import WHEEL_NAMES
from emulator.output.files import atomic_write
from emulator.scenario import record, verdicts
from emulator.scenario.runner import Result
from emulator.scenario.verdicts import Outcome

#: The channel column of an offline run's log (a live run's names the channel it ran on).
LOG_CHANNEL = "vcan0"


def candump_line(t_s: float, msg, channel: str = LOG_CHANNEL) -> str:
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    return f"({t_s:.6f}) {channel} {ident}#{bytes(msg.data).hex().upper()}\n"


def write_log(result: Result, path: Path, channel: str = LOG_CHANNEL) -> None:
    with atomic_write(path) as f:
        for t, m in result.recording.bus:
            f.write(candump_line(t, m, channel))


def write_csv(result: Result, path: Path) -> None:
    """The trace CSV, built and written a block of rows at a time (a soak run's as well)."""
    rec = result.recording
    with atomic_write(path, newline="") as f:
        w = csv.writer(f)
        w.writerow(rec.model_names())
        for block in rec.model_chunks():
            w.writerows([f"{row[0]:.2f}", *(f"{v:.6g}" for v in row[1:])] for row in block.tolist())


#: The signals of the figure's first two panels: chambers, then reservoirs and circuits.
CHAMBER_SIGNALS = frozenset(f"{k}_kpa" for k in ("pk1", "pk2", "pk3", "pk4")) | {
    f"sensor.pk{j}" for j in range(1, 5)
}
CIRCUIT_SIGNALS = frozenset(f"{k}_kpa" for k in ("pz1", "pz2", "pz3", "p12", "p22", "p2"))
#: ... and, with the vehicle, its speeds and the wheels' slips.
VEHICLE_SPEED_SIGNALS = frozenset({"v_kmh", *(f"w_{w}_kmh" for w in WHEEL_NAMES)})
SLIP_SIGNALS = frozenset(f"slip_{w}" for w in WHEEL_NAMES)


#: How each kind of expectation is drawn: a line style of its own (the colour is the expectation's).
KIND_STYLES = {
    "within": {"linestyles": "-", "lw": 1.3},
    "status": {"linestyles": "-", "lw": 1.3},
    "never_exceeds": {"linestyles": "-.", "lw": 1.3},
    "reaches": {"linestyles": ":", "lw": 1.8},
}


def _expectation_marks(scn, rec, panels: dict[frozenset[str], object]) -> None:
    """Each bound of a within / never_exceeds / reaches expectation on the panel whose signals it names
    (``panels``: signals -> axes), over its window, in its kind's style and a colour of its own,
    labelled with its id and kind; a reaches also marks its deadline (the event plus ``within``)."""
    import matplotlib.pyplot as plt

    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    t_end = (rec.n_rows - 1) * rec.frame_s
    drawn = 0
    for e in getattr(scn, "expectations", ()):
        a = e.args
        names = set(a.get("signals", ()))
        ax = next((ax for group, ax in panels.items() if names and names <= group), None)
        if ax is None or e.kind not in KIND_STYLES:
            continue
        if "at" in a:
            t0 = t1 = a["at"]
        else:
            t0, t1 = a.get("during", (0.0, t_end))
        levels = [a[k] for k in ("min", "max", "equals") if k in a]
        deadline = None
        if e.kind == "reaches":
            if "value" not in a:
                continue
            event = verdicts.event_time(rec, scn, a["after"])
            levels, t0, t1 = [a["value"]], (event or 0.0), t_end
            deadline = None if event is None else event + a["within"]
        color = colors[(drawn + 5) % len(colors)]
        drawn += 1
        for i, level in enumerate(levels):
            ax.hlines(
                level,
                t0,
                max(t1, t0 + rec.frame_s),
                colors=color,
                **KIND_STYLES[e.kind],
                label=f"{e.id} ({e.kind})" if i == 0 else None,
            )
        if deadline is not None:
            ax.axvline(deadline, color=color, ls=":", lw=1.0)


#: Points per trace in a figure at most: a longer run is drawn as each bucket's minimum and maximum.
PLOT_POINTS = 20_000


def thinned(t: np.ndarray, v: np.ndarray, points: int = PLOT_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """``(t, v)`` with at most about ``points`` points: each bucket of rows gives its minimum and its
    maximum in their order, so that a spike of one frame in a soak run still shows."""
    n = len(v)
    if n <= points:
        return t, v
    size = -(-n // (points // 2))
    cut = n - n % size
    buckets = v[:cut].reshape(-1, size)
    filled = np.where(np.isnan(buckets), np.inf, buckets)
    lo, hi = np.argmin(filled, axis=1), np.argmax(np.where(np.isnan(buckets), -np.inf, buckets), axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    base = np.arange(len(buckets)) * size
    idx = np.column_stack([base + first, base + second]).ravel()
    if cut < n:
        idx = np.concatenate([idx, [n - 1]])
    return t[idx], v[idx]


def _trace(rec, t: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    return thinned(t, rec.column(name, cached=False))


def write_plot(result: Result, path: Path) -> None:
    """The PNG of :func:`figure`, written whole or not at all."""
    import matplotlib.pyplot as plt

    fig = figure(result)
    try:
        with atomic_write(path, "wb") as f:
            fig.savefig(f, format="png", dpi=100)
    finally:
        plt.close(fig)


def figure(result: Result):
    """The figure of a scenario's run: chambers (model and sensor), reservoirs and circuits, the
    pedal; with a vehicle its speeds, slips and the modulators' commands; the fault windows shaded,
    each expectation's bound in its kind's style, labelled with its id."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from emulator.output import plot

    rec, scn = result.recording, result.scenario
    t = rec.t
    turns = rec.vehicle and plot.turned(rec.column("Y_m", cached=False), rec.column("psi_deg", cached=False))
    ratios = [3, 3, 2] + ([3, 2, 2] if rec.vehicle else []) + ([5] if turns else [])
    fig = plt.figure(figsize=(11, 9 + 6 * rec.vehicle + 5 * turns), constrained_layout=True)
    grid = fig.add_gridspec(len(ratios), 1, height_ratios=ratios)
    n_time = len(ratios) - turns
    axes = [fig.add_subplot(grid[0])]
    axes += [fig.add_subplot(grid[i], sharex=axes[0]) for i in range(1, n_time)]
    for a in axes[:-1]:
        a.tick_params(labelbottom=False)
    labels = {"pk1": "S1 front left", "pk2": "S2 front right", "pk3": "S3 rear left", "pk4": "S4 rear right"}
    ax = axes[0]
    for j, (k, label) in enumerate(labels.items()):
        ax.plot(*_trace(rec, t, f"{k}_kpa"), color=f"C{j}", label=f"{label} (model)", **plot._side(j))
        ax.plot(*_trace(rec, t, f"sensor.{k}"), ls=":", color=f"C{j}", lw=1.0, label=f"{k} sensor")
    ax.set_ylabel("chamber pressure\n[kPa gauge]")
    ax.set_title(f"{scn.name}: {'PASS' if result.passed else 'FAIL'}")
    ax = axes[1]
    for j, name in enumerate(("pz1", "pz2", "pz3")):
        ax.plot(*_trace(rec, t, f"{name}_kpa"), color=f"C{j}", label=name.replace("pz", "Z"), **plot.THREE[j])
    for j, name in enumerate(("p12", "p22", "p2")):
        ax.plot(*_trace(rec, t, f"{name}_kpa"), color=f"C{j + 3}", label=name, **plot.THREE[j])
    ax.set_ylabel("reservoir and circuit\n[kPa gauge]")
    ax = axes[2]
    ax.step(*_trace(rec, t, "pedal_pct"), where="post", color="k", label="demand applied")
    ax.set_ylabel("pedal [%]")
    ax.set_ylim(-5, 105)
    panels = {CHAMBER_SIGNALS: axes[0], CIRCUIT_SIGNALS: axes[1]}
    if rec.vehicle:
        speeds, slips, commands = axes[3:6]
        speeds.plot(*_trace(rec, t, "v_kmh"), color="k", lw=2, label="vehicle")
        for j, w in enumerate(WHEEL_NAMES):
            speeds.plot(*_trace(rec, t, f"w_{w}_kmh"), color=f"C{j}", label=f"wheel {w}", **plot._side(j))
            slips.plot(*_trace(rec, t, f"slip_{w}"), color=f"C{j}", label=f"slip {w}", **plot._side(j))
        speeds.set_ylabel("speed [km/h]")
        slips.set_ylabel("slip [1]")
        slips.set_ylim(-0.05, 1.05)
        bits = np.column_stack([rec.column(f"valves_{w}", cached=False) for w in WHEEL_NAMES])
        plot.command_states(commands, t, bits)
        panels |= {VEHICLE_SPEED_SIGNALS: speeds, SLIP_SIGNALS: slips}
    axes[-1].set_xlabel("simulated time [s]")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, w in enumerate(rec.faults):
        end = w.end_s if w.end_s is not None else t[-1]
        for a in axes:
            a.axvspan(
                w.start_s,
                end,
                color=colors[(j + 3) % len(colors)],
                alpha=0.12,
                label=f"fault {w.id} ({w.kind})" if a is axes[0] else None,
            )
    _expectation_marks(scn, rec, panels)
    if turns:
        c = rec.coefficients
        l_f, length = c[vehicle_slot(KV.LF)], c[vehicle_slot(KV.L)]
        x, y = rec.column("X_m", cached=False), rec.column("Y_m", cached=False)
        psi = np.radians(rec.column("psi_deg", cached=False))
        path = fig.add_subplot(grid[n_time])
        plot.draw_path(path, x, y, psi, rec.frame_s, l_f, length - l_f)
    for a in axes:
        a.grid(True, alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(
                loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, borderaxespad=0
            )  # not on a trace
    return fig


#: What the trace CSV and the candump log take, about: per value, and per frame [bytes].
CSV_BYTES_PER_VALUE = 10
LOG_BYTES_PER_FRAME = 45


def write_outputs(
    result: Result,
    out: Path,
    *,
    plot: bool = True,
    trace: bool = True,
    log: bool = True,
    channel: str = LOG_CHANNEL,
) -> list[Path]:
    """``<name>.csv`` (``trace``), ``<name>.log`` (``log``, its channel column ``channel``) and
    ``<name>.png`` (``plot``) in ``out``; the paths written."""
    stem = output_stem(result.scenario.name)
    paths = []
    wanted = (
        (trace, ".csv", write_csv),
        (log, ".log", partial(write_log, channel=channel)),
        (plot, ".png", write_plot),
    )
    for asked, suffix, write in wanted:
        if asked:
            paths.append(out / f"{stem}{suffix}")  # not with_suffix: a name may hold a dot (7.5)
            write(result, paths[-1])
    return paths


def output_stem(name: str) -> str:
    """The file name (without suffix) of a run named ``name``: the name, with what a file name cannot
    hold (a path separator, NUL) as ``_``."""
    return "".join("_" if c in "/\\\0" else c for c in name) or "_"


def disk_needed(
    duration_s: float, db, frame_s: float, *, trace: bool = True, log: bool = True
) -> tuple[int, int]:
    """About how many bytes a run of ``duration_s`` takes: in the temporary folder while it runs (the
    recording, :mod:`emulator.output.spill`), and in the output folder (CSV, log)."""
    rows = round(duration_s / frame_s) + 1
    per_row = record.bytes_per_row(db, frame_s)
    frames = record.frames_per_row(db, frame_s)
    width = len(record.BUS_COLUMNS) + len(record.STATUS_COLUMNS) + record.ROW_DTYPE["y"].shape[0]
    out = rows * (
        (width * CSV_BYTES_PER_VALUE if trace else 0) + (frames * LOG_BYTES_PER_FRAME if log else 0)
    )
    return rows * per_row, out


def junit(results: Sequence[Outcome], path: Path, suite: str = "emulator-scenarios") -> None:
    """One testcase per expectation, named ``scenario/expectation``; failures carry measured and bound."""
    root = ET.Element("testsuites", name=suite)
    total = sum(len(r.verdicts) for r in results)
    failed = sum(not v.passed for r in results for v in r.verdicts)
    root.set("tests", str(total))
    root.set("failures", str(failed))
    for r in results:
        s = ET.SubElement(
            root,
            "testsuite",
            name=r.scenario.name,
            tests=str(len(r.verdicts)),
            failures=str(sum(not v.passed for v in r.verdicts)),
            errors="0",
            time=f"{r.wall_s:.3f}",
            file=str(r.scenario.file),
        )
        for v in r.verdicts:
            case = ET.SubElement(
                s,
                "testcase",
                classname=r.scenario.name,
                name=v.name,
                time=f"{r.wall_s / max(1, len(r.verdicts)):.3f}",
            )
            text = f"measured {v.measured}; expected {v.bound}"
            if v.passed:
                ET.SubElement(case, "system-out").text = text
            else:
                ET.SubElement(case, "failure", message=text, type=v.kind).text = text
    ET.indent(root)
    with atomic_write(path, "wb") as f:
        ET.ElementTree(root).write(f, encoding="utf-8", xml_declaration=True)


def junit_error(message: str, path: Path, suite: str = "emulator-scenarios") -> None:
    """A JUnit file for a run that could not start (a file refused): one testcase in error, the message
    as its text, so that CI shows why."""
    root = ET.Element("testsuites", name=suite, tests="1", failures="0", errors="1")
    s = ET.SubElement(root, "testsuite", name="validation", tests="1", failures="0", errors="1")
    case = ET.SubElement(s, "testcase", classname="validation", name="validation")
    ET.SubElement(case, "error", message=message, type="validation").text = message
    ET.indent(root)
    with atomic_write(path, "wb") as f:
        ET.ElementTree(root).write(f, encoding="utf-8", xml_declaration=True)


def table(results: Sequence[Outcome], unit: str = "scenario") -> str:
    """The terminal summary: one line per verdict, then the totals (``unit``: scenario or case)."""
    rows = [("verdict", "scenario/expectation", "measured", "bound")]
    for r in results:
        for v in r.verdicts:
            rows.append(("PASS" if v.passed else "FAIL", v.name, v.measured, v.bound))
    widths = [min(max(len(row[i]) for row in rows), cap) for i, cap in enumerate((7, 90, 60, 44))]
    lines = []
    for k, row in enumerate(rows):
        # a long cell goes on in its own column on the lines below: nothing is cut off
        cells = [
            textwrap.wrap(c, w, break_on_hyphens=False) or [""] for c, w in zip(row, widths, strict=True)
        ]
        for j in range(max(len(c) for c in cells)):
            parts = [(c[j] if j < len(c) else "").ljust(w) for c, w in zip(cells, widths, strict=True)]
            lines.append("  ".join(parts).rstrip())
        if k == 0:
            lines.append("  ".join("-" * w for w in widths))
    n = sum(len(r.verdicts) for r in results)
    failed = sum(not v.passed for r in results for v in r.verdicts)
    sim = sum(r.scenario.duration_s for r in results)
    wall = sum(r.wall_s for r in results)
    ratio = sim / wall if wall > 0 else np.inf
    lines.append(
        f"{n - failed} of {n} verdicts passed in {len(results)} {unit}(s); "
        f"{sim:.1f} s simulated; the runs took {wall:.2f} s ({ratio:.0f}x real time)"
    )
    return "\n".join(lines)
