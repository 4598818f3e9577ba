"""A scenario's ``demand:``: the timeline the scenario's tester sends, or the EBS under test's.

Breakpoints go through ``emulator simulate``'s own parser (the same messages);
segments (hold, step, ramp, sine), a CSV of t,percent, or the BRAKE_DEMAND
frames of a candump log (replayed frame for frame).
"""

from __future__ import annotations

from typing import Any

import cantools

from emulator.inputs import profile
from emulator.scenario import timeline
from emulator.scenario.document import Path_, path_text
from emulator.scenario.reader import Reader
from emulator.scenario.spec import DEMAND_FORMS, DemandSpec, Segment

SEGMENT_KINDS = ("hold", "step", "ramp", "sine")


def breakpoints(r: Reader, value: Any, path: Path_) -> tuple[tuple[float, float], ...]:
    """Breakpoints as ``emulator simulate --pedal`` takes them (the same parser, the same messages)."""
    text = r.text(value, path, what="breakpoints 't:percent,t:percent,...'")
    try:
        prof = profile.parse(text, option=path_text(path), low=0.0, high=100.0, unit="%")
    except profile.ProfileError as exc:
        raise r.wrapped(path, exc) from None
    return tuple(zip(prof.times, prof.values, strict=True))


def _percent(r: Reader, body: dict, key: str, q: Path_) -> float:
    return r.number(r.required(body, key, q), (*q, key), low=0, high=100, unit="%")


def _seconds(r: Reader, body: dict, key: str, q: Path_) -> float:
    return r.number(r.required(body, key, q), (*q, key), low=0, unit="s", strict_low=True)


def _segment(r: Reader, kind: str, body: Any, q: Path_) -> Segment:
    if kind == "hold":
        return Segment("hold", duration_s=r.number(body, q, low=0, unit="s", strict_low=True))
    if kind == "step":
        return Segment("step", to=r.number(body, q, low=0, high=100, unit="%"))
    if kind == "ramp":
        b = r.mapping(body, q, ("to", "over"))
        return Segment("ramp", to=_percent(r, b, "to", q), duration_s=_seconds(r, b, "over", q))
    b = r.mapping(body, q, ("mean", "amplitude", "period", "for"))
    mean, amp = _percent(r, b, "mean", q), _percent(r, b, "amplitude", q)
    if mean - amp < 0 or mean + amp > 100:
        raise r.fail((*q, "amplitude"), f"{amp:g}: mean +- amplitude must stay within 0-100 %")
    return Segment(
        "sine",
        duration_s=_seconds(r, b, "for", q),
        mean=mean,
        amplitude=amp,
        period_s=_seconds(r, b, "period", q),
    )


def segments(r: Reader, value: Any, path: Path_) -> tuple[Segment, ...]:
    out = []
    for i, item in enumerate(r.items(value, path, "segments")):
        p = (*path, i)
        m = r.mapping(item, p, SEGMENT_KINDS)
        if len(m) != 1:
            raise r.fail(p, f"expected exactly one of {', '.join(SEGMENT_KINDS)}")
        ((kind, body),) = m.items()
        out.append(_segment(r, kind, body, (*p, kind)))
    if not out:
        raise r.fail(path, "expected at least one segment")
    return tuple(out)


def demand(r: Reader, value: Any, db: cantools.database.can.Database) -> DemandSpec:
    path: Path_ = ("demand",)
    m = r.mapping(value, path, ("source", "timeout_ms", "policy", *DEMAND_FORMS))
    source = r.choice(m.get("source", "internal"), (*path, "source"), ("internal", "external"))
    timeout = int(r.number(m.get("timeout_ms", 100), (*path, "timeout_ms"), low=10, high=60_000, unit="ms"))
    policy = r.choice(m.get("policy", "release"), (*path, "policy"), ("release", "hold"))
    forms = [f for f in DEMAND_FORMS if f in m]
    if source == "external":
        if forms:
            raise r.fail(
                (*path, forms[0]), "an external demand comes from the EBS under test: give no timeline"
            )
        return DemandSpec(source, timeout, policy, "external")
    if len(forms) != 1:
        raise r.fail(path, f"expected exactly one timeline: {', '.join(DEMAND_FORMS)} (found {len(forms)})")
    form = forms[0]
    q = (*path, form)
    if form == "breakpoints":
        return DemandSpec(source, timeout, policy, form, breakpoints=breakpoints(r, m[form], q))
    if form == "segments":
        return DemandSpec(source, timeout, policy, form, segments=segments(r, m[form], q))
    file = r.file(m[form], q)
    if form == "csv":
        return DemandSpec(source, timeout, policy, form, breakpoints=timeline.read_csv(file), file=file)
    if form == "log":  # candump .log, .asc or .blf, by suffix
        return DemandSpec(source, timeout, policy, form, file=file, replay=timeline.read_log(file, db))
    return DemandSpec(source, timeout, policy, form, file=file, replay=timeline.read_candump(file, db))
