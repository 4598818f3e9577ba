"""``emulator campaign``: scenarios over a parameter matrix, on all local cores or a Dask cluster."""

from __future__ import annotations

import argparse
from pathlib import Path

from emulator.cli import wall_time_s
from emulator.cli.commands import help_of
from emulator.output import progress
from emulator.output.files import check_output_file, check_output_folder
from emulator.scenario import report
from emulator.scenario.campaign import load_campaign, run_dask, run_local
from emulator.scenario.document import ScenarioError


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "campaign",
        help=help_of("campaign"),
        description="Runs every case of a campaign file (docs/scenarios.md, Campaigns): each scenario "
        "for each combination of the matrix's parameter values and faults, offline, in worker processes "
        "on all local cores, or with --dask on a Dask distributed cluster. Prints one summary table and "
        "writes one JUnit file. Exit status 0 only when every verdict passes.",
    )
    p.add_argument("path", metavar="CAMPAIGN", help="campaign file (.yaml)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: all cores)")
    p.add_argument("--dask", metavar="ADDRESS", help="run on the Dask scheduler at ADDRESS (tcp://host:8786)")
    p.add_argument("--junit", metavar="PATH", help="write a JUnit XML report (one testcase per expectation)")
    p.add_argument(
        "--out", metavar="DIR", help="write each case's CSV, candump log and PNG into DIR, and DIR/junit.xml"
    )
    p.add_argument("--no-plot", action="store_true", help="with --out: no PNG")
    p.set_defaults(func=_do_campaign)


def _do_campaign(args: argparse.Namespace) -> int:
    if args.out:
        check_output_folder(args.out, "--out")
    if args.junit:
        check_output_file(args.junit, "--junit")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: expected at least 1")
    try:
        campaign = load_campaign(args.path)  # every case validated before any runs
    except ScenarioError as exc:
        if args.junit:  # CI reads the report: say there why nothing ran
            report.junit_error(str(exc), Path(args.junit), suite="campaign")
        raise
    where = f"Dask at {args.dask}" if args.dask else f"{args.workers or 'all'} local worker(s)"
    print(f"campaign {campaign.name}: {len(campaign.cases)} case(s) on {where}", flush=True)
    with progress.bar(total=len(campaign.cases), unit="case", delay=0.0, leave=True) as bar:
        keep = args.out is not None
        if args.dask:
            results = run_dask(campaign.cases, args.dask, bar.update, keep_recording=keep)
        else:
            results = run_local(campaign.cases, args.workers, bar.update, keep_recording=keep)
    print(report.table(results, unit="case"))
    if args.junit:
        report.junit(results, Path(args.junit), suite=campaign.name)
        print(f"wrote {args.junit}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        stems: dict[str, str] = {}
        for r in results:  # one set of files per case, never one case's over another's
            stem = report.output_stem(r.scenario.name)
            if stem in stems:
                raise RuntimeError(
                    f"cases {stems[stem]!r} and {r.scenario.name!r} would write the same files"
                )
            stems[stem] = r.scenario.name
        written = 0
        for r in results:
            written += len(report.write_outputs(r, out, plot=not args.no_plot))
            r.recording = None  # written: let it go
        report.junit(results, out / "junit.xml", suite=campaign.name)
        print(f"wrote {written + 1} file(s) in {out}/: the outputs of {len(results)} case(s) and junit.xml")
    print(f"wall time {wall_time_s():.1f} s (start-up, cases, outputs)")
    return 0 if all(r.passed for r in results) else 1
