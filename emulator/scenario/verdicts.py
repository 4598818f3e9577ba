"""Expectations judged on a recording: each verdict carries what was measured and the bound.

Times are resolved to frame rows (10 ms); "reaches" interpolates between the
two rows around the crossing. A signal without a value (NaN: a sensor sending
an indication, a message not yet seen) fails any bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from emulator.scenario.record import Recording
from emulator.scenario.spec import Expectation, Scenario

EPS = 1e-9


@dataclass
class Outcome:
    """A run's verdicts, for the reports: ``scenario`` has a name, a file and a duration_s."""

    scenario: Any
    verdicts: list[Verdict]
    wall_s: float
    log: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(v.passed for v in self.verdicts)


@dataclass(frozen=True)
class Verdict:
    scenario: str
    id: str
    kind: str
    passed: bool
    measured: str
    bound: str

    @property
    def name(self) -> str:
        return f"{self.scenario}/{self.id}"


def _rows(rec: Recording, args: dict) -> slice:
    if "at" in args:
        r = round(args["at"] / rec.frame_s)
        return slice(r, r + 1)
    if "during" in args:
        t0, t1 = args["during"]
        return slice(round(t0 / rec.frame_s), round(t1 / rec.frame_s) + 1)
    return slice(0, rec.n_rows)


def _where(args: dict) -> str:
    if "at" in args:
        return f" at {args['at']:g} s"
    if "during" in args:
        return f" during {args['during'][0]:g}-{args['during'][1]:g} s"
    return ""


def event_time(rec: Recording, scn: Scenario, after: float | str) -> float | None:
    """The time [s] of an expectation's reference event (None: it never happened)."""
    if not isinstance(after, str):
        return float(after)
    pedal = rec.column("pedal_pct")
    if after == "demand_start":
        idx = np.flatnonzero(pedal > EPS)
        return float(idx[0] * rec.frame_s) if idx.size else None
    if after == "release_start":
        top = int(np.argmax(pedal))
        later = np.flatnonzero(pedal[top:] < pedal[top] - EPS)
        return float((top + later[0]) * rec.frame_s) if later.size else None
    kind, _, fid = after.partition(":")
    window = next(w for w in rec.faults if w.id == fid)
    return window.start_s if kind == "fault" else window.end_s


def _fmt(x: float) -> str:
    return "no value" if math.isnan(x) else f"{x:.4g}"


def _within(rec: Recording, e: Expectation) -> tuple[bool, str, str]:
    rows = _rows(rec, e.args)
    lo, hi = e.args.get("min", -math.inf), e.args.get("max", math.inf)
    if "equals" in e.args:
        lo = hi = e.args["equals"]
    parts, ok = [], True
    for name in e.args["signals"]:
        v = rec.column(name)[rows]
        vmin, vmax = (float(np.min(v)), float(np.max(v))) if v.size else (math.nan, math.nan)
        good = v.size > 0 and not np.any(np.isnan(v)) and vmin >= lo - EPS and vmax <= hi + EPS
        ok &= good
        parts.append(f"{name} {_fmt(vmin)}" + ("" if vmin == vmax else f"..{_fmt(vmax)}"))
    if "equals" in e.args:
        bound = f"= {e.args['equals']:g}"
    else:
        bound = f"[{'' if lo == -math.inf else f'{lo:g}'}, {'' if hi == math.inf else f'{hi:g}'}]"
    return ok, ", ".join(parts) + _where(e.args), bound + _where(e.args)


def _never_exceeds(rec: Recording, e: Expectation) -> tuple[bool, str, str]:
    rows = _rows(rec, e.args)
    worst, ok, who = -math.inf, True, ""
    for name in e.args["signals"]:
        v = rec.column(name)[rows]
        m = float(np.max(v)) if v.size else math.nan
        ok &= not math.isnan(m) and m <= e.args["max"] + EPS
        if math.isnan(m) or m > worst:
            worst, who = m, name
    return ok, f"max {_fmt(worst)} ({who}){_where(e.args)}", f"<= {e.args['max']:g}{_where(e.args)}"


def _crossing(t: np.ndarray, v: np.ndarray, start: int, level: float, rising: bool) -> float | None:
    for i in range(start, len(v)):
        hit = v[i] >= level if rising else v[i] <= level
        if hit:
            if i == start:
                return float(t[i])
            a, b = v[i - 1], v[i]
            frac = (level - a) / (b - a) if b != a else 1.0
            return float(t[i - 1] + frac * (t[i] - t[i - 1]))
    return None


def _reaches(rec: Recording, scn: Scenario, e: Expectation) -> tuple[bool, str, str]:
    a = e.args
    t_ref = event_time(rec, scn, a["after"])
    event = a["after"] if isinstance(a["after"], str) else f"t = {a['after']:g} s"
    bound = f"within {a['within']:g} s of {event}"
    if t_ref is None:
        return False, f"{event} never happened", bound
    start = round(t_ref / rec.frame_s)
    rising = a["direction"] == "rising"
    worst, who, ok = -math.inf, "", True
    for name in a["signals"]:
        v = rec.column(name)
        if "fraction_of_final" in a:
            level = a["fraction_of_final"] * v[-1]
            target = f"{a['fraction_of_final']:.0%} of its final {v[-1]:.4g}"
        else:
            level = a["value"]
            target = f"{level:g}"
        t_hit = _crossing(rec.t, v, start, level, rising)
        delay = math.inf if t_hit is None else t_hit - t_ref
        ok &= delay <= a["within"] + EPS
        if delay > worst:
            worst, who = delay, f"{name} to {target}"
    measured = "never" if worst == math.inf else f"{worst:.3f} s"
    return ok, f"{measured} (slowest: {who})", bound


def _frame_rate(rec: Recording, e: Expectation) -> tuple[bool, str, str]:
    a = e.args
    t0, t1 = a.get("during", (0.0, (rec.n_rows - 1) * rec.frame_s))
    times = rec.frame_times(a["message"])
    n = int(np.count_nonzero((times >= t0 - EPS) & (times < t1 - EPS)))
    rate = n / (t1 - t0) if t1 > t0 else math.nan
    lo, hi = a.get("min_hz", 0.0), a.get("max_hz", math.inf)
    ok = not math.isnan(rate) and lo - EPS <= rate <= hi + EPS
    bound = f"{lo:g}..{'' if hi == math.inf else f'{hi:g}'} Hz during {t0:g}-{t1:g} s"
    return ok, f"{rate:.4g} Hz ({n} frames of {a['message']})", bound


def judge(scn: Scenario, rec: Recording) -> list[Verdict]:
    out = []
    for e in scn.expectations:
        if e.kind in ("within", "status"):
            ok, measured, bound = _within(rec, e)
        elif e.kind == "never_exceeds":
            ok, measured, bound = _never_exceeds(rec, e)
        elif e.kind == "reaches":
            ok, measured, bound = _reaches(rec, scn, e)
        else:
            ok, measured, bound = _frame_rate(rec, e)
        out.append(Verdict(scn.name, e.id, e.kind, bool(ok), measured, bound))
    return out
