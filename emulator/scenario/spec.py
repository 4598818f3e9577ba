"""What a scenario file says, validated before anything runs.

Every mistake is refused with the file, the line, the key path, the value
and what was expected (:class:`~emulator.scenario.document.ScenarioError`).
The schema is documented in ``docs/scenarios.md``; this module is its
definition.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from emulator.bus import dbc
from emulator.faults.catalogue import CATALOGUE, message_target, seam_of
from emulator.faults.injector import Fault
from emulator.faults.params import FaultError
from emulator.inputs import profile
from emulator.model import parameters
from emulator.model.parameters import ParameterError, ParameterSet
from emulator.model.states import RESERVOIR_CIRCUITS
from emulator.scenario import timeline
from emulator.scenario.document import Document, Path_, ScenarioError, load, path_text

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
TOP_KEYS = (
    "name",
    "description",
    "duration_s",
    "parameters",
    "force",
    "initial",
    "demand",
    "faults",
    "expect",
)
DEMAND_FORMS = ("breakpoints", "segments", "csv", "candump")
EXPECTATION_KINDS = ("within", "never_exceeds", "reaches", "frame_rate", "status")
LONG_PIPE_LENGTHS = tuple(f"pipes.pipe{n}_length" for n in (5, 6, 8, 9))


@dataclass(frozen=True)
class Segment:
    """One piece of a demand timeline: hold, step, ramp or sine (see docs/scenarios.md)."""

    kind: str
    duration_s: float = 0.0
    to: float = 0.0
    mean: float = 0.0
    amplitude: float = 0.0
    period_s: float = 1.0


@dataclass(frozen=True)
class DemandSpec:
    source: str  # internal: the scenario sends BRAKE_DEMAND; external: the EBS under test does
    timeout_ms: int
    policy: str
    form: str  # one of DEMAND_FORMS
    breakpoints: tuple[tuple[float, float], ...] = ()
    segments: tuple[Segment, ...] = ()
    file: Path | None = None
    replay: timeline.Replay | None = None

    def pedal_per_frame(self, n_rows: int) -> np.ndarray:
        """The commanded pedal [%] at each frame boundary (breakpoints, segments, csv)."""
        if self.form == "segments":
            return timeline.from_segments(self.segments, n_rows)
        return timeline.from_breakpoints(self.breakpoints, n_rows)


@dataclass(frozen=True)
class FaultSpec:
    id: str
    kind: str
    start_s: float
    end_s: float | None
    params: dict[str, Any]
    line: int


@dataclass(frozen=True)
class Expectation:
    id: str
    kind: str
    args: dict[str, Any]
    line: int


@dataclass
class Scenario:
    name: str
    description: str
    duration_s: float
    file: Path
    params: ParameterSet
    overrides: dict[str, Any]
    drained: tuple[str, ...]
    demand: DemandSpec
    faults: list[FaultSpec]
    expectations: list[Expectation]
    document: Document = field(repr=False)

    def make_faults(self, db) -> list[Fault]:
        """Fresh fault objects (seeded generators, delay lines start empty): one set per run."""
        out = []
        for f in self.faults:
            kind = CATALOGUE[f.kind]
            obj = kind.build(f.params, lambda name: message_target(db, name))
            out.append(Fault(f.id, f.kind, seam_of(kind, f.params), obj, f.start_s, f.end_s, dict(f.params)))
        return out


class _Reader:
    """Typed access to the document with errors that say where."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc

    def fail(self, path: Path_, message: str) -> ScenarioError:
        return self.doc.error(path, message)

    def mapping(self, value: Any, path: Path_, allowed: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(path, f"{_show(value)}: expected a mapping with keys {', '.join(allowed)}")
        for key in value:
            if key not in allowed:
                raise self.fail((*path, key), f"unknown key (expected one of {', '.join(allowed)})")
        return value

    def any_mapping(self, value: Any, path: Path_, what: str) -> dict[str, Any]:
        """A mapping with keys of the caller's choosing (checked by the caller)."""
        if not isinstance(value, dict):
            raise self.fail(path, f"{_show(value)}: expected a mapping of {what}")
        return value

    def required(self, m: dict[str, Any], key: str, path: Path_) -> Any:
        if key not in m:
            raise self.fail(path, f"missing key {key!r}")
        return m[key]

    def number(self, value: Any, path: Path_, *, low: float | None = None, high: float | None = None,
               unit: str = "", strict_low: bool = False) -> float:  # fmt: skip
        what = "a number"
        if low is not None:
            what += f" {'>' if strict_low else '>='} {low:g}"
        if high is not None:
            what += f" {'and ' if low is not None else ''}<= {high:g}"
        what += f" {unit}" if unit else ""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"{_show(value)}: expected {what}")
        x = float(value)
        too_low = low is not None and (x <= low if strict_low else x < low)
        if too_low or (high is not None and x > high) or x != x:
            raise self.fail(path, f"{_show(value)}: expected {what}")
        return x

    def text(self, value: Any, path: Path_, pattern: re.Pattern | None = None, what: str = "a string") -> str:
        if (
            not isinstance(value, str)
            or not value.strip()
            or (pattern is not None and not pattern.match(value))
        ):
            raise self.fail(path, f"{_show(value)}: expected {what}")
        return value

    def choice(self, value: Any, path: Path_, choices: tuple[str, ...]) -> str:
        if value not in choices:
            raise self.fail(path, f"{_show(value)}: expected one of {', '.join(choices)}")
        return value

    def items(self, value: Any, path: Path_, what: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(path, f"{_show(value)}: expected a list of {what}")
        return value

    def file(self, value: Any, path: Path_) -> Path:
        name = self.text(value, path, what="a file name")
        p = self.doc.relative(name)
        if not p.is_file():
            raise self.fail(path, f"{name!r}: no such file ({p})")
        return p


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _breakpoints(r: _Reader, value: Any, path: Path_) -> tuple[tuple[float, float], ...]:
    """Breakpoints as ``emulator simulate --pedal`` takes them (the same parser, the same messages)."""
    text = r.text(value, path, what="breakpoints 't:percent,t:percent,...'")
    try:
        prof = profile.parse(text, option=path_text(path), low=0.0, high=100.0, unit="%")
    except profile.ProfileError as exc:
        raise ScenarioError(f"{r.doc.file}:{r.doc.line(path)}: {exc}") from None
    return tuple(zip(prof.times, prof.values, strict=True))


def _segments(r: _Reader, value: Any, path: Path_) -> tuple[Segment, ...]:
    out = []
    for i, item in enumerate(r.items(value, path, "segments")):
        p = (*path, i)
        m = r.mapping(item, p, ("hold", "step", "ramp", "sine"))
        if len(m) != 1:
            raise r.fail(p, "expected exactly one of hold, step, ramp, sine")
        ((kind, body),) = m.items()
        q = (*p, kind)
        if kind == "hold":
            out.append(Segment("hold", duration_s=r.number(body, q, low=0, unit="s", strict_low=True)))
        elif kind == "step":
            out.append(Segment("step", to=r.number(body, q, low=0, high=100, unit="%")))
        elif kind == "ramp":
            b = r.mapping(body, q, ("to", "over"))
            to = r.number(r.required(b, "to", q), (*q, "to"), low=0, high=100, unit="%")
            over = r.number(r.required(b, "over", q), (*q, "over"), low=0, unit="s", strict_low=True)
            out.append(Segment("ramp", to=to, duration_s=over))
        else:
            b = r.mapping(body, q, ("mean", "amplitude", "period", "for"))
            mean = r.number(r.required(b, "mean", q), (*q, "mean"), low=0, high=100, unit="%")
            amp = r.number(r.required(b, "amplitude", q), (*q, "amplitude"), low=0, high=100, unit="%")
            if mean - amp < 0 or mean + amp > 100:
                raise r.fail((*q, "amplitude"), f"{amp:g}: mean +- amplitude must stay within 0-100 %")
            period = r.number(r.required(b, "period", q), (*q, "period"), low=0, unit="s", strict_low=True)
            dur = r.number(r.required(b, "for", q), (*q, "for"), low=0, unit="s", strict_low=True)
            out.append(Segment("sine", duration_s=dur, mean=mean, amplitude=amp, period_s=period))
    if not out:
        raise r.fail(path, "expected at least one segment")
    return tuple(out)


def _demand(r: _Reader, value: Any) -> DemandSpec:
    path: Path_ = ("demand",)
    m = r.mapping(value, path, ("source", "timeout_ms", "policy", *DEMAND_FORMS))
    source = r.choice(m.get("source", "internal"), (*path, "source"), ("internal", "external"))
    timeout = r.number(m.get("timeout_ms", 100), (*path, "timeout_ms"), low=10, high=60_000, unit="ms")
    policy = r.choice(m.get("policy", "release"), (*path, "policy"), ("release", "hold"))
    forms = [f for f in DEMAND_FORMS if f in m]
    if source == "external":
        if forms:
            raise r.fail(
                (*path, forms[0]), "an external demand comes from the EBS under test: give no timeline"
            )
        return DemandSpec(source, int(timeout), policy, "external")
    if len(forms) != 1:
        raise r.fail(path, f"expected exactly one timeline: {', '.join(DEMAND_FORMS)} (found {len(forms)})")
    form = forms[0]
    q = (*path, form)
    if form == "breakpoints":
        return DemandSpec(source, int(timeout), policy, form, breakpoints=_breakpoints(r, m[form], q))
    if form == "segments":
        return DemandSpec(source, int(timeout), policy, form, segments=_segments(r, m[form], q))
    file = r.file(m[form], q)
    if form == "csv":
        return DemandSpec(source, int(timeout), policy, form, breakpoints=timeline.read_csv(file), file=file)
    replay = timeline.read_candump(file, dbc.default())
    return DemandSpec(source, int(timeout), policy, form, file=file, replay=replay)


def _faults(r: _Reader, value: Any, duration: float) -> list[FaultSpec]:
    out: list[FaultSpec] = []
    seen: set[str] = set()
    for i, item in enumerate(r.items(value, ("faults",), "faults")):
        p: Path_ = ("faults", i)
        if not isinstance(item, dict) or "kind" not in item:
            raise r.fail(p, f"{_show(item)}: expected a mapping with a kind (emulator faults lists them)")
        kind_name = item["kind"]
        kind = CATALOGUE.get(kind_name) if isinstance(kind_name, str) else None
        if kind is None:
            raise r.fail((*p, "kind"), f"{_show(kind_name)}: expected a fault kind ({', '.join(CATALOGUE)})")
        allowed = ("id", "kind", "start", "end", *(q.name for q in kind.params))
        m = r.mapping(item, p, allowed)
        fid = r.text(m.get("id", f"{kind.name}-{i}"), (*p, "id"), NAME, "an id of letters, digits, _ . -")
        if fid in seen:
            raise r.fail((*p, "id"), f"{fid!r}: given to two faults")
        seen.add(fid)
        start = r.number(m.get("start", 0.0), (*p, "start"), low=0, high=duration, unit="s")
        end = None
        if "end" in m:
            end = r.number(m["end"], (*p, "end"), low=start, high=duration, unit="s")
            if end <= start:
                raise r.fail((*p, "end"), f"{end:g}: expected a time after start ({start:g} s)")
        given = {k: v for k, v in m.items() if k not in ("id", "kind", "start", "end")}
        try:
            kind.build(given, lambda name: message_target(dbc.default(), name))
        except FaultError as exc:
            key, _, rest = str(exc).partition(": ")
            if key in given:  # the path names the parameter: say it once
                raise r.fail((*p, key), rest) from None
            raise r.fail(p, str(exc)) from None
        out.append(FaultSpec(fid, kind.name, start, end, given, r.doc.line(p)))
    return out


#: Per kind of expectation: the keys it takes (beyond id and kind) and which are required.
EXPECTATION_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "within": (("signal", "signals", "min", "max", "at", "during"), ()),
    "never_exceeds": (("signal", "signals", "max", "during"), ("max",)),
    "reaches": (("signal", "signals", "value", "fraction_of_final", "direction", "after", "within"),
                ("after", "within")),
    "frame_rate": (("message", "min_hz", "max_hz", "during"), ("message",)),
    "status": (("signal", "equals", "min", "max", "at", "during"), ("signal",)),
}  # fmt: skip
EVENT = re.compile(r"^(demand_start|release_start|(fault|fault_end):[A-Za-z0-9][A-Za-z0-9_.-]*)$")


def _window(r: _Reader, value: Any, path: Path_, duration: float) -> tuple[float, float]:
    items = r.items(value, path, "two times [from, to]")
    if len(items) != 2:
        raise r.fail(path, f"{_show(value)}: expected two times [from, to]")
    t0 = r.number(items[0], (*path, 0), low=0, high=duration, unit="s")
    t1 = r.number(items[1], (*path, 1), low=t0, high=duration, unit="s")
    return t0, t1


def _expectations(r: _Reader, value: Any, duration: float, faults: list[FaultSpec]) -> list[Expectation]:
    from emulator.scenario import signals

    out: list[Expectation] = []
    seen: set[str] = set()
    fault_ids = {f.id for f in faults}
    for i, item in enumerate(r.items(value, ("expect",), "expectations")):
        p: Path_ = ("expect", i)
        if not isinstance(item, dict) or "kind" not in item:
            raise r.fail(p, f"{_show(item)}: expected a mapping with a kind ({', '.join(EXPECTATION_KINDS)})")
        kind = r.choice(item["kind"], (*p, "kind"), EXPECTATION_KINDS)
        keys, required = EXPECTATION_KEYS[kind]
        m = r.mapping(item, p, ("id", "kind", *keys))
        eid = r.text(r.required(m, "id", p), (*p, "id"), NAME, "an id of letters, digits, _ . -")
        if eid in seen:
            raise r.fail((*p, "id"), f"{eid!r}: given to two expectations")
        seen.add(eid)
        for key in required:
            r.required(m, key, p)
        args: dict[str, Any] = {}
        if kind == "frame_rate":
            args["message"] = r.choice(m["message"], (*p, "message"), signals.MESSAGES)
            for key in ("min_hz", "max_hz"):
                if key in m:
                    args[key] = r.number(m[key], (*p, key), low=0, unit="Hz")
            if not ("min_hz" in args or "max_hz" in args):
                raise r.fail(p, "expected min_hz or max_hz")
        else:
            names: list[str]
            if kind == "status":
                names = [r.choice(m["signal"], (*p, "signal"), signals.STATUS_SIGNALS)]
                names = [f"status.{names[0]}"]
            elif "signal" in m and "signals" in m:
                raise r.fail(p, "give signal or signals, not both")
            elif "signal" in m:
                names = [m["signal"]]
            elif "signals" in m:
                names = r.items(m["signals"], (*p, "signals"), "signal names")
            else:
                raise r.fail(p, "missing key 'signal' (or 'signals')")
            for j, name in enumerate(names):
                q = (*p, "signals", j) if "signals" in m else (*p, "signal")
                if not isinstance(name, str) or not signals.known(name):
                    raise r.fail(q, f"{_show(name)}: expected a signal ({signals.HELP})")
            args["signals"] = names
            for key in ("min", "max", "value", "equals"):
                if key in m:
                    args[key] = r.number(m[key], (*p, key))
            if "fraction_of_final" in m:
                args["fraction_of_final"] = r.number(m["fraction_of_final"], (*p, "fraction_of_final"), low=0,
                                                     high=1, strict_low=True)  # fmt: skip
            if kind in ("within", "status") and not any(k in args for k in ("min", "max", "equals")):
                raise r.fail(p, "expected min, max or equals")
            if kind == "reaches":
                if ("value" in args) == ("fraction_of_final" in args):
                    raise r.fail(p, "expected value or fraction_of_final (one of them)")
                args["direction"] = r.choice(
                    m.get("direction", "rising"), (*p, "direction"), ("rising", "falling")
                )
                args["within"] = r.number(m["within"], (*p, "within"), low=0, unit="s", strict_low=True)
                after = m["after"]
                if isinstance(after, str):
                    if not EVENT.match(after):
                        raise r.fail((*p, "after"), f"{_show(after)}: expected a time [s] or demand_start, "
                                                    "release_start, fault:<id>, fault_end:<id>")  # fmt: skip
                    ref = after.split(":", 1)[1] if ":" in after else None
                    if ref is not None and ref not in fault_ids:
                        raise r.fail((*p, "after"), f"{after!r}: no fault has the id {ref!r}")
                    args["after"] = after
                else:
                    args["after"] = r.number(after, (*p, "after"), low=0, high=duration, unit="s")
        if "at" in m:
            if "during" in m:
                raise r.fail(p, "give at or during, not both")
            args["at"] = r.number(m["at"], (*p, "at"), low=0, high=duration, unit="s")
        if "during" in m:
            args["during"] = _window(r, m["during"], (*p, "during"), duration)
        out.append(Expectation(eid, kind, args, r.doc.line(p)))
    if not out:
        raise r.fail(("expect",), "expected at least one expectation: a scenario without one has no verdict")
    return out


def parse(doc: Document, base: ParameterSet | None = None) -> Scenario:
    r = _Reader(doc)
    top = r.mapping(doc.data, (), TOP_KEYS)
    for key in ("name", "description", "duration_s", "demand", "expect"):
        r.required(top, key, ())
    name = r.text(top["name"], ("name",), NAME, "a name of letters, digits, _ . -")
    description = r.text(top["description"], ("description",), what="a description")
    duration = r.number(top["duration_s"], ("duration_s",), low=0, high=3600, unit="s", strict_low=True)
    frames = duration / timeline.FRAME_S
    if abs(frames - round(frames)) > 1e-6:
        frame_ms = timeline.FRAME_S * 1e3
        raise r.fail(("duration_s",), f"{duration:g}: expected a whole number of {frame_ms:g} ms frames")
    force = top.get("force", False)
    if not isinstance(force, bool):
        raise r.fail(("force",), f"{_show(force)}: expected true or false")
    overrides = r.any_mapping(top.get("parameters", {}), ("parameters",), "parameter names to values")
    params = base or parameters.load()
    expanded: dict[str, Any] = {}
    for key, val in overrides.items():  # long_pipe_m: the four long pipes at once, as --long-pipe-m
        for target in LONG_PIPE_LENGTHS if key == "long_pipe_m" else (key,):
            expanded[target] = (key, val)
    for target, (key, val) in expanded.items():
        try:
            params = parameters.apply_overrides(params, {target: val}, force=force, source=str(doc.file))
        except ParameterError as exc:
            raise r.fail(("parameters", key), str(exc)) from None
    drained: tuple[str, ...] = ()
    if "initial" in top:
        init = r.mapping(top["initial"], ("initial",), ("drained",))
        names = r.items(init.get("drained", []), ("initial", "drained"), "reservoirs")
        for j, nm in enumerate(names):
            r.choice(nm, ("initial", "drained", j), tuple(RESERVOIR_CIRCUITS))
        drained = tuple(names)
    demand = _demand(r, top["demand"])
    faults = _faults(r, top.get("faults", []), duration)
    expectations = _expectations(r, top["expect"], duration, faults)
    return Scenario(name, description, duration, doc.file, params, dict(overrides), drained, demand, faults,
                    expectations, doc)  # fmt: skip


def load_scenario(path: str | Path, base: ParameterSet | None = None) -> Scenario:
    return parse(load(path), base)
