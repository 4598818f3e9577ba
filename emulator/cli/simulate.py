"""``emulator simulate``: the model offline over a pedal or plunger profile, to CSV and PNG."""

from __future__ import annotations

import argparse
import math

import numpy as np
from tqdm import tqdm

from emulator.cli.model_args import add_model_arguments, params_from_namespace
from emulator.inputs import profile
from emulator.inputs.profile import PEDAL_FULL_PCT
from emulator.model.coefficients import K
from emulator.model.states import CHAMBERS
from emulator.output import csv_trace
from emulator.runner.offline import FRAME_S, simulate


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
        "--frame-ms", type=float, default=FRAME_S * 1e3, metavar="MS", help="frame length [ms] (default 10)"
    )
    p.add_argument("--csv", metavar="PATH", help="write the trace as CSV")
    p.add_argument("--plot", metavar="PATH.png", help="write a figure")
    add_model_arguments(p)
    p.set_defaults(func=_do_simulate)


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
    if not (math.isfinite(args.frame_ms) and 0.1 <= args.frame_ms <= 1000):
        raise ValueError(f"--frame-ms {args.frame_ms}: must be between 0.1 and 1000 ms")
    frame_s = args.frame_ms / 1e3
    n_frames = round(args.duration / frame_s)
    if abs(n_frames * frame_s - args.duration) > 1e-9 * max(1.0, args.duration):
        raise ValueError(f"--duration {args.duration} s is not a whole number of {args.frame_ms} ms frames")
    yh = prof.per_frame(n_frames + 1, frame_s)
    with tqdm(total=n_frames, unit="frame", delay=1.0, desc="simulate", leave=False) as bar:
        trace = simulate(params, yh, frame_s=frame_s, on_frame=lambda _n: bar.update())
    if args.csv:
        csv_trace.write(trace, args.csv)
        print(f"wrote {args.csv} ({n_frames + 1} rows)")
    if args.plot:
        title = (
            f"{params.name}: long pipes {params.si('pipes.pipe5_length'):g} m, supply "
            f"{params.si('supply.p_s') / 1e3:g} kPa, relay exhaust {params.option('relay_valve.exhaust')}"
        )
        from emulator.output import plot  # matplotlib: imported only when a figure is made

        plot.write(trace, args.plot, title)
        print(f"wrote {args.plot}")
    pk = trace.y[:, list(CHAMBERS)] - trace.coefficients[K.PA]
    print(f"simulated {n_frames * frame_s:g} s; peak chamber pressure {np.max(pk) / 1e3:.1f} kPa gauge")
    return 0
