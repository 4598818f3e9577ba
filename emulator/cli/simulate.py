"""``emulator simulate``: the model offline over a pedal or plunger profile, to CSV and PNG."""

from __future__ import annotations

import argparse
import contextlib
import math

import numpy as np
from tqdm import tqdm

from emulator.cli.model_args import add_model_arguments, params_from_namespace
from emulator.inputs import profile
from emulator.inputs.profile import PEDAL_FULL_PCT
from emulator.model.coefficients import K
from emulator.model.states import CHAMBERS
from emulator.output import csv_trace
from emulator.output.plot_format import plot_format
from emulator.runner.offline import Trace, default_frame_s, stream


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="run the model offline over a pedal profile",
        description="Integrate the air-brake model frame by frame (input held over each frame) "
        "and write a CSV with one row per frame boundary and/or a PNG figure.",
    )
    demand = p.add_mutually_exclusive_group(required=True)
    demand.add_argument(
        "--pedal",
        metavar="T:PCT,...",
        help="pedal breakpoints 'seconds:percent', linear between; 100 %% = yh_full",
    )
    demand.add_argument("--plunger-mm", metavar="T:MM,...", help="plunger travel yh breakpoints 'seconds:mm'")
    p.add_argument("--duration", type=float, required=True, metavar="S", help="simulated time [s]")
    p.add_argument(
        "--frame-ms",
        type=float,
        default=None,
        metavar="MS",
        help="frame length [ms] (default: the DBC's, 10)",
    )
    p.add_argument("--csv", metavar="PATH", help="write the trace as CSV")
    p.add_argument("--plot", metavar="PATH.png", help="write a figure (.png, .jpg, .svg or .pdf by suffix)")
    add_model_arguments(p)
    p.set_defaults(func=_do_simulate)


#: Rows the figure keeps at most: a longer run is plotted from every k-th row.
PLOT_ROWS = 20_000


def _do_simulate(args: argparse.Namespace) -> int:
    params = params_from_namespace(args)
    yh_full = params.si("input.yh_full")
    if args.pedal is not None:
        prof = profile.parse(args.pedal, option="--pedal", low=0.0, high=PEDAL_FULL_PCT, unit="%")
        prof = prof.scaled(profile.plunger_m(1.0, yh_full))
    else:
        prof = profile.parse(args.plunger_mm, option="--plunger-mm", low=0.0, high=yh_full * 1e3, unit="mm")
        prof = prof.scaled(1e-3)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration {args.duration}: must be a positive number of seconds")
    if args.frame_ms is None:
        args.frame_ms = default_frame_s() * 1e3
    if not (math.isfinite(args.frame_ms) and 0.1 <= args.frame_ms <= 1000):
        raise ValueError(f"--frame-ms {args.frame_ms}: must be between 0.1 and 1000 ms")
    if args.plot:
        plot_format(args.plot)  # refused before anything runs
    frame_s = args.frame_ms / 1e3
    n_frames = round(args.duration / frame_s)
    if abs(n_frames * frame_s - args.duration) > 1e-9 * max(1.0, args.duration):
        raise ValueError(f"--duration {args.duration} s is not a whole number of {args.frame_ms} ms frames")
    every = max(1, -(-(n_frames + 1) // PLOT_ROWS))
    kept: list[Trace] = []
    peak = -math.inf
    chunks = stream(params, lambda a, b: prof.rows(a, b, frame_s), n_frames, frame_s=frame_s)
    with contextlib.ExitStack() as stack:
        out = stack.enter_context(csv_trace.CsvTrace(args.csv)) if args.csv else None
        bar = stack.enter_context(tqdm(total=n_frames, unit="frame", delay=1.0, desc="simulate", leave=False))
        for chunk in chunks:
            if out is not None:
                out.write(chunk)
            peak = max(peak, float(np.max(chunk.y[:, list(CHAMBERS)] - chunk.coefficients[K.PA])))
            if args.plot:
                kept.append(_every(chunk, every))
            bar.update(min(len(chunk.y), n_frames - chunk.first_row))  # the last chunk is row N alone
    if out is not None:
        print(f"wrote {args.csv} ({out.rows} rows)")
    if args.plot:
        from emulator.output import plot  # matplotlib: imported only when a figure is made

        title = (
            f"{params.name}: long pipes {params.si('pipes.pipe5_length'):g} m, supply "
            f"{params.si('supply.p_s') / 1e3:g} kPa, relay exhaust {params.option('relay_valve.exhaust')}"
        )
        plot.write(
            _joined(kept, frame_s * every),
            args.plot,
            title + (f" (every {every}th row)" if every > 1 else ""),
        )
        print(f"wrote {args.plot}")
    print(f"simulated {n_frames * frame_s:g} s; peak chamber pressure {peak / 1e3:.1f} kPa gauge")
    return 0


def _every(chunk: Trace, k: int) -> Trace:
    """The rows of ``chunk`` whose index is a multiple of ``k``."""
    rows = slice(-chunk.first_row % k, None, k)
    return Trace(chunk.frame_s, chunk.y[rows].copy(), chunk.yh_m[rows].copy(), chunk.accepted[rows],
                 chunk.rejected[rows], chunk.coefficients, chunk.params)  # fmt: skip


def _joined(chunks: list[Trace], frame_s: float) -> Trace:
    first = chunks[0]
    return Trace(frame_s, np.concatenate([c.y for c in chunks]), np.concatenate([c.yh_m for c in chunks]),
                 np.concatenate([c.accepted for c in chunks]), np.concatenate([c.rejected for c in chunks]),
                 first.coefficients, first.params)  # fmt: skip
