"""Campaigns: scenarios over a parameter matrix (and a list of faults), on all local cores or on Dask.

A campaign file names scenario files and a matrix; every combination is one
case, run offline exactly as ``emulator scenario`` runs it. Cases are
validated before any runs, executed by worker processes (or Dask workers),
and reported in case order, so a local run and a Dask run give the same
verdicts. A case's name says what it varies:
``fmvss121-actuation[pipe5_length=10,p_s=689.5,fault=leak-pk1]``.
"""

from __future__ import annotations

import copy
import glob
import hashlib
import itertools
import os
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from emulator.scenario.document import Document, ScenarioError, load
from emulator.scenario.loader import parse
from emulator.scenario.reader import NAME, NAME_TEXT, Reader, show
from emulator.scenario.spec import Scenario
from emulator.scenario.verdicts import Outcome

TOP_KEYS = ("name", "description", "scenarios", "matrix", "force")
MATRIX_KEYS = ("parameters", "faults")


@dataclass(frozen=True)
class Case:
    """One scenario with one set of overrides and at most one extra fault."""

    name: str
    file: Path
    overrides: tuple[tuple[str, Any], ...] = ()
    fault: dict[str, Any] | None = None
    force: bool = False
    #: Where the campaign gave the fault (its file and line), for errors about it.
    fault_origin: tuple[Path, int, tuple] | None = None
    #: Where the campaign gave each overridden parameter (name, (its file, line, key path)).
    parameter_origins: tuple[tuple[str, tuple[Path, int, tuple]], ...] = ()

    def scenario(self) -> Scenario:
        doc = load(self.file)
        data = copy.deepcopy(doc.data)
        if not isinstance(data, dict):
            raise ScenarioError(f"{self.file}:1: (top level): expected a mapping")
        data["name"] = _case_id(self.name)
        if self.overrides:
            data["parameters"] = {**(data.get("parameters") or {}), **dict(self.overrides)}
        if self.force:
            data["force"] = True
        origins = {("parameters", name): origin for name, origin in self.parameter_origins}
        if self.fault is not None:
            data["faults"] = [*(data.get("faults") or []), dict(self.fault)]
            if self.fault_origin is not None:
                origins[("faults", len(data["faults"]) - 1)] = self.fault_origin
        try:
            return parse(Document(doc.file, data, doc.lines, origins))
        except ScenarioError as exc:
            raise ScenarioError(f"campaign case {self.name}: {exc}") from None


@dataclass(frozen=True)
class CaseInfo:
    """What the reports need of a case (as of a scenario)."""

    name: str
    file: Path
    duration_s: float


@dataclass
class CaseResult(Outcome):
    """A case's outcome (its scenario: a :class:`CaseInfo`), with its recording when asked for."""

    recording: Any = None


@dataclass
class Campaign:
    name: str
    description: str
    file: Path
    cases: list[Case]


def _case_id(name: str) -> str:
    """A scenario name for a case name (outputs are named after it)."""
    return "".join(c if c.isalnum() or c in "_.-" else "_" for c in name).strip("_")


def _value_text(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _fault_label(fault: dict[str, Any] | None) -> str:
    if fault is None:
        return "none"
    return str(
        fault.get("id")
        or "-".join(str(v) for k, v in fault.items() if k in ("kind", "at", "sensor", "message", "pipe"))
    )


def load_campaign(path: str | Path) -> Campaign:
    """The campaign of ``path`` with every case validated (each case's scenario parses)."""
    doc = load(path)
    r = Reader(doc)
    top = r.mapping(doc.data, (), TOP_KEYS)
    for key in ("name", "scenarios"):
        r.required(top, key, ())
    name = r.text(top["name"], ("name",), NAME, f"a name of {NAME_TEXT}")
    description = top.get("description", "")
    force = top.get("force", False)
    if not isinstance(force, bool):
        raise r.fail(("force",), f"{show(force)}: expected true or false")
    files: list[Path] = []
    for i, item in enumerate(r.items(top["scenarios"], ("scenarios",), "scenario files or globs")):
        pattern = r.text(item, ("scenarios", i), what="a scenario file or glob")
        is_glob = any(c in pattern for c in "*?[")
        where = doc.relative(
            pattern
        )  # an absolute pattern as it is, a relative one from the campaign's folder
        matched = sorted(Path(p) for p in glob.glob(str(where))) if is_glob else [where]
        if not matched or not all(p.is_file() for p in matched):
            raise r.fail(("scenarios", i), f"{pattern!r}: no such scenario file")
        files.extend(matched)
    matrix = r.mapping(top.get("matrix", {}), ("matrix",), MATRIX_KEYS)
    axes: list[tuple[str, list[Any]]] = []
    params = r.any_mapping(matrix.get("parameters", {}), ("matrix", "parameters"), "parameter names to lists")
    parameter_origins = []
    for key, values in params.items():
        at = ("matrix", "parameters", key)
        values = r.items(values, at, "values")
        if not values:
            raise r.fail(at, "expected at least one value")
        axes.append((key, values))
        parameter_origins.append((key, (doc.file, doc.line(at), at)))
    faults: list[tuple[dict[str, Any] | None, tuple[Path, int, tuple] | None]] = [(None, None)]
    if "faults" in matrix:
        faults = []
        for i, f in enumerate(r.items(matrix["faults"], ("matrix", "faults"), "faults (or none)")):
            if f == "none" or f is None:
                faults.append((None, None))
            elif isinstance(f, dict):
                at = ("matrix", "faults", i)
                faults.append((f, (doc.file, doc.line(at), at)))
            else:
                raise r.fail(("matrix", "faults", i), f"{show(f)}: expected a fault mapping or none")
    cases: list[Case] = []
    for file in files:
        base = load(file).data
        base_name = base.get("name", file.stem) if isinstance(base, dict) else file.stem
        for combo in itertools.product(*(values for _, values in axes)):
            overrides = tuple(zip((k for k, _ in axes), combo, strict=True))
            for fault, origin in faults:
                labels = [f"{k.rsplit('.', 1)[-1]}={_value_text(v)}" for k, v in overrides]
                if "faults" in matrix:
                    labels.append(f"fault={_fault_label(fault)}")
                case_name = f"{base_name}[{','.join(labels)}]" if labels else str(base_name)
                cases.append(Case(case_name, file, overrides, fault, force, origin, tuple(parameter_origins)))
    seen: set[str] = set()
    for case in cases:
        if case.name in seen:
            raise r.fail(("scenarios",), f"two cases are both named {case.name!r}")
        seen.add(case.name)
        case.scenario()  # validates: a bad combination is refused before anything runs
    return Campaign(name, str(description), doc.file, cases)


@dataclass(frozen=True)
class Job:
    """A case as a worker gets it: self-contained, parsed on the client (the scenario with its demand
    data and parameter set as data: no file is read on the worker), and the client's sources."""

    name: str
    file: Path
    scenario: Scenario
    sources: str
    #: Send the recording back (for the client to write the case's CSV, log and PNG).
    keep_recording: bool = False


def jobs(cases: Iterable[Case], keep_recording: bool = False) -> list[Job]:
    key = sources_key()
    return [Job(case.name, case.file, case.scenario(), key, keep_recording) for case in cases]


def sources_key() -> str:
    """The emulator's version and a digest of every source file of the package it runs."""
    import emulator

    root = Path(emulator.__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode())
        digest.update(path.read_bytes())
    return f"{emulator.__version__}+{digest.hexdigest()[:12]}"


def run_case(job: Job) -> CaseResult:
    """Run one case offline (in a worker process or on a Dask worker)."""
    from emulator.scenario.runner import run_offline

    here = sources_key()
    if here != job.sources:
        import socket

        raise RuntimeError(
            f"worker {socket.gethostname()} runs emulator {here}, the client {job.sources}: "
            "install the same version on every worker"
        )
    result = run_offline(job.scenario)
    verdicts = [replace(v, scenario=job.name) for v in result.verdicts]
    info = CaseInfo(job.name, job.file, job.scenario.duration_s)
    return CaseResult(
        info, verdicts, result.wall_s, result.log, result.recording if job.keep_recording else None
    )


def run_local(
    cases: list[Case],
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    keep_recording: bool = False,
) -> list[CaseResult]:
    """Every case on ``workers`` processes (default: all cores); results in case order."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    workers = workers or os.cpu_count() or 1
    results: list[CaseResult | None] = [None] * len(cases)
    context = multiprocessing.get_context("spawn")  # no fork of a process that has threads and LLVM
    with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = {pool.submit(run_case, job): i for i, job in enumerate(jobs(cases, keep_recording))}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            if progress is not None:
                progress(1)
    return [r for r in results if r is not None]


def run_dask(
    cases: list[Case],
    address: Any,
    progress: Callable[[int], None] | None = None,
    keep_recording: bool = False,
) -> list[CaseResult]:
    """Every case on the Dask distributed cluster at ``address`` (or a Client / cluster object)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise RuntimeError("--dask needs the distributed package: pip install distributed") from None
    own = not hasattr(address, "submit")
    client = Client(address) if own else address
    try:
        futures = client.map(run_case, jobs(cases, keep_recording), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[CaseResult | None] = [None] * len(cases)
        for future in as_completed(futures):
            results[index[future.key]] = future.result()
            if progress is not None:
                progress(1)
    finally:
        if own:
            client.close()
    return [r for r in results if r is not None]


def verdict_table(results: Iterable[CaseResult]) -> list[tuple[str, bool, str, str]]:
    """(name, passed, measured, bound) of every verdict, in case order: what two runs must agree on."""
    return [(v.name, v.passed, v.measured, v.bound) for r in results for v in r.verdicts]
