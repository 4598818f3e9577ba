"""``emulator scenario``: run scenario files, offline (default) or live on a bus, with verdicts."""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

from tqdm import tqdm

from emulator.bus import dbc
from emulator.cli.bus_args import add_bus_arguments, open_bus
from emulator.scenario import report
from emulator.scenario.document import ScenarioError
from emulator.scenario.loader import load_scenario
from emulator.scenario.runner import Result, run_offline
from emulator.scenario.timeline import FRAME_S


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "scenario",
        help="run scenario files (demand, faults, expectations) and give verdicts",
        description="Runs each scenario (docs/scenarios.md) offline in simulated time, as fast as the "
        "model goes, or with --live on a CAN bus in real time. Every file is validated before anything "
        "runs. Writes per scenario <name>.csv (traces), <name>.log (candump -L of the bus) and <name>.png "
        "(fault windows shaded) into --out, prints a summary table, and with --junit one JUnit XML file. "
        "Exit status 0 only when every verdict passes (1: a verdict failed, 2: an error).",
    )
    p.add_argument("paths", nargs="+", metavar="PATH", help="scenario files (.yaml)")
    p.add_argument(
        "--out", default="out/scenarios", metavar="DIR", help="folder for the outputs (default %(default)s)"
    )
    p.add_argument("--junit", metavar="PATH", help="write a JUnit XML report (one testcase per expectation)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG plots (faster)")
    p.add_argument("--live", action="store_true", help="run in real time on the bus given by the bus options")
    p.add_argument(
        "--demand",
        choices=("scenario", "external"),
        default="scenario",
        help="live: the scenario sends BRAKE_DEMAND (default) or the EBS under test does (external)",
    )
    add_bus_arguments(p)
    p.set_defaults(func=_do_scenario)


#: The bus options (python-can's), which only a --live run uses.
BUS_OPTIONS = {"interface": "-i/--interface", "channel": "-c/--channel", "bitrate": "-b/--bitrate",
               "bus_kwargs": "--bus-kwargs", "fd": "--fd", "data_bitrate": "--data-bitrate",
               "timing": "--timing"}  # fmt: skip


def _abs_runner(scn, args: argparse.Namespace, db):
    """The reference ABS of a live ``abs: reference`` scenario: a process of its own, or a thread where
    the bus does not cross processes (python-can virtual)."""
    if scn.valves is None or not scn.valves.abs:
        return None
    from emulator.scenario.live import AbsProcess, AbsThread

    if args.interface == "virtual":
        return AbsThread(open_bus(args), db)
    return AbsProcess(functools.partial(open_bus, args))


def _do_scenario(args: argparse.Namespace) -> int:
    given = [flag for attr, flag in BUS_OPTIONS.items() if getattr(args, attr, None) not in (None, False)]
    if given and not args.live:
        raise ValueError(f"{', '.join(given)}: bus options are for --live runs; offline, a scenario runs in "
                         "simulated time on no bus (add --live, or leave them out)")  # fmt: skip
    try:
        scenarios = [load_scenario(path) for path in args.paths]  # all validated before any runs
    except ScenarioError as exc:
        if args.junit:  # CI reads the report: say there why nothing ran
            report.junit_error(str(exc), Path(args.junit))
        raise
    names = [s.name for s in scenarios]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"two scenarios are named {dupes[0]!r}: their outputs would collide")
    if args.demand == "external" and not args.live:
        raise ValueError("--demand external needs --live: offline, nobody else is on the bus")
    for scn in scenarios:
        if scn.demand.form == "external" and not args.live:
            raise ValueError(f"{scn.file}: its demand is external (the EBS under test's): run it with --live")
    db = dbc.load()
    out = Path(args.out)
    results: list[Result] = []
    for scn in scenarios:
        if args.live:
            from emulator.scenario.live import run_live

            bus = open_bus(args)
            try:
                result = run_live(scn, bus, lambda: open_bus(args), db, external=args.demand == "external",
                                  on_log=lambda line: print(line, flush=True),
                                  abs_runner=_abs_runner(scn, args, db))  # fmt: skip
            finally:
                bus.shutdown()
        else:
            n_frames = round(scn.duration_s / FRAME_S)
            with tqdm(total=n_frames, unit="frame", delay=1.0, desc=scn.name, leave=False) as bar:
                result = run_offline(scn, db, progress=bar.update)
        report.write_outputs(result, out, plot=not args.no_plot)
        results.append(result)
        state = "pass" if result.passed else "FAIL"
        print(f"{scn.name}: {state} ({scn.duration_s:g} s simulated in {result.wall_s:.2f} s)", flush=True)
    print(report.table(results))
    if args.junit:
        report.junit(results, Path(args.junit))
        print(f"wrote {args.junit}")
    print(f"outputs in {out}/")
    sys.stdout.flush()
    return 0 if all(r.passed for r in results) else 1
