"""The figure of a run: chamber, circuit and reservoir pressures, rod strokes and pedal."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from emulator.model.coefficients import K
from emulator.model.states import WHEEL_NAMES, S
from emulator.model.units import KMH_PER_MPS
from emulator.output.files import atomic_write
from emulator.output.plot_format import plot_format
from emulator.output.trace import Trace
from emulator.vehicle import stops

FRONT = ((S.pk1, "S1 front left"), (S.pk2, "S2 front right"))
REAR = ((S.pk3, "S3 rear left"), (S.pk4, "S4 rear right"))
CIRCUIT = (
    (S.p12, "p12 section 1 delivery"),
    (S.p22, "p22 section 2 delivery"),
    (S.p4, "p4 relay control"),
    (S.p2, "p2 relay output"),
)
RESERVOIRS = ((S.pz1, "Z1"), (S.pz2, "Z2"), (S.pz3, "Z3"))


def figure(trace: Trace, title: str, vehicle: bool = False):
    """A matplotlib figure of ``trace``; with the ``vehicle``, a panel of wheel and vehicle speeds
    and one of the modulators' command bits under it."""
    t = trace.t
    pa = trace.coefficients[K.PA]
    y = trace.y

    def kpa(s: S):
        return (y[:, s] - pa) / 1e3

    rows = 6 if vehicle else 4
    fig, axes = plt.subplots(
        rows,
        1,
        sharex=True,
        figsize=(10, 11 + 4 * vehicle),
        constrained_layout=True,
        gridspec_kw={"height_ratios": [3, 3, 3, 3, 3, 2][:rows]},
    )
    ax = axes[0]
    for s, label in FRONT:
        ax.plot(t, kpa(s), label=label)
    for s, label in REAR:
        ax.plot(t, kpa(s), "--", label=label)
    ax.set_ylabel("chamber pressure\n[kPa gauge]")
    ax.set_title(title)
    ax = axes[1]
    for s, label in CIRCUIT:
        ax.plot(t, kpa(s), label=label)
    ax.set_ylabel("circuit pressure\n[kPa gauge]")
    ax = axes[2]
    for s, label in RESERVOIRS:
        ax.plot(t, kpa(s), label=label)
    ax.set_ylabel("reservoir pressure\n[kPa gauge]")
    ax = axes[3]
    for j, s in enumerate((S.x1, S.x2, S.x3, S.x4)):
        ax.plot(t, y[:, s] * 1e3, "-" if j < 2 else "--", label=f"x{j + 1} rod S{j + 1}")
    ax.set_ylabel("rod stroke [mm]")
    ax.set_xlabel("time [s]")
    pedal = ax.twinx()
    yh_full = trace.params.si("input.yh_full")
    pedal.step(t, trace.yh_m / yh_full * 100.0, where="post", color="k", lw=1, label="pedal")
    pedal.set_ylabel("pedal [%]")
    pedal.set_ylim(-5, 105)
    if vehicle:
        _vehicle_panels(trace, axes[4], axes[5])
        axes[3].set_xlabel("")
        axes[5].set_xlabel("time [s]")
    for a in axes:
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right", fontsize=8)
    pedal.legend(loc="center right", fontsize=8)
    return fig


def _vehicle_panels(trace: Trace, speeds, valves) -> None:
    """Wheel speeds (w r) and the vehicle's speed [km/h]; each wheel's command bits (1 B, 2 I, 4 E)."""
    t, y = trace.t, trace.y
    speeds.plot(t, stops.speeds_mps(y) * KMH_PER_MPS, color="k", lw=2, label="vehicle")
    wheels = stops.wheel_speeds_kmh(y, trace.coefficients)
    for j, name in enumerate(WHEEL_NAMES):
        speeds.plot(t, wheels[:, j], "-" if j < 2 else "--", lw=1, label=f"wheel {name}")
    speeds.set_ylabel("speed [km/h]")
    bits = np.zeros((len(t), 4)) if trace.valve_inputs is None else trace.valve_inputs[:, :4]
    for j, name in enumerate(WHEEL_NAMES):  # one band per wheel: 0 pass, 1 hold, 5 dump, 3 apply
        valves.step(t, bits[:, j] / 8.0 + 3 - j, where="post", lw=1, label=f"{name}")
    valves.set_yticks([3 - j for j in range(4)], list(WHEEL_NAMES))
    valves.set_ylabel("commands\n(bits / 8 per wheel)")


def save(fig, path: str | Path) -> None:
    """Save ``fig`` in the format of ``path``'s suffix; the file appears complete or not at all."""
    fmt = plot_format(path)
    try:
        with atomic_write(path, "wb") as f:
            fig.savefig(f, format=fmt, dpi=110)
    finally:
        plt.close(fig)


def write(trace: Trace, path: str | Path, title: str, vehicle: bool = False) -> None:
    """Save the figure of ``trace``."""
    save(figure(trace, title, vehicle), path)


def write_bus_trace(
    times: list[float], series: dict[str, list[float]], pedal: list[float], path: str | Path, title: str
) -> None:
    """Chamber pressures as a receiver saw them on the bus, with the pedal demand; PNG, atomically."""
    fig, ax = plt.subplots(figsize=(10, 5), constrained_layout=True)
    for name, values in series.items():
        ax.plot(times, values, "-" if name[-2] == "F" else "--", label=name.removeprefix("Pressure"))
    ax.set_xlabel("time since the tester started [s]")
    ax.set_ylabel("CHAMBER_PRESSURES [kPa gauge]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    twin = ax.twinx()
    twin.plot(times, pedal, color="k", lw=1, label="BRAKE_DEMAND pedal")
    twin.set_ylabel("pedal [%]")
    twin.set_ylim(-5, 105)
    twin.legend(loc="upper right", fontsize=8)
    save(fig, path)


def write_abs_trace(times: list[float], rows: dict[str, list[float]], path: str | Path, title: str) -> None:
    """A closed-loop stop as the bus carried it: wheel and vehicle speeds, slip, chamber pressures and
    valve commands; PNG (or by suffix), atomically. ``rows``: WheelSpeed<W>, VehicleSpeed, Pressure<W>,
    Valves<W> by signal name."""
    wheels = ("FL", "FR", "RL", "RR")
    fig, (ax_v, ax_s, ax_p, ax_c) = plt.subplots(
        4,
        1,
        figsize=(10, 11),
        sharex=True,
        constrained_layout=True,
        gridspec_kw={"height_ratios": [3, 2, 3, 2]},
    )
    v = np.asarray(rows["VehicleSpeed"])
    ax_v.plot(times, v, color="k", lw=1.5, label="vehicle (EMULATOR_TRUTH)")
    for w in wheels:
        ax_v.plot(times, rows[f"WheelSpeed{w}"], lw=0.9, label=w)
        wheel = np.asarray(rows[f"WheelSpeed{w}"])
        slip = np.where(v > 1.0, (v - wheel) / np.maximum(v, 1.0), 0.0)
        ax_s.plot(times, slip, lw=0.9, label=w)
        ax_p.plot(times, rows[f"Pressure{w}"], lw=0.9, label=w)
    for j, w in enumerate(wheels):
        bits = np.asarray(rows[f"Valves{w}"], dtype=int)
        level = 4 * (3 - j)
        ax_c.step(
            times, level + np.where(bits & 4, 2, np.where(bits & 1, 1, 0)), where="post", lw=0.9, label=w
        )
    ax_v.set_ylabel("speed [km/h]")
    ax_v.set_title(title)
    ax_s.set_ylabel("slip [1]")
    ax_s.set_ylim(-0.05, 1.05)
    ax_p.set_ylabel("CHAMBER_PRESSURES [kPa]")
    ax_c.set_ylabel("VALVE_COMMANDS")
    ax_c.set_yticks(
        [4 * (3 - j) + k for j in range(4) for k in (0, 1, 2)],
        [f"{w} {s}" for w in wheels for s in ("pass", "hold", "dump")],
        fontsize=6,
    )
    ax_c.set_xlabel("time since the driver braked [s]")
    for ax in (ax_v, ax_s, ax_p, ax_c):
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    save(fig, path)
