"""A scenario's ``faults:``: each checked against the catalogue and the DBC the run will use."""

from __future__ import annotations

from typing import Any

import cantools

from emulator.faults.catalogue import CATALOGUE, message_target
from emulator.faults.params import FaultError
from emulator.scenario.document import Path_
from emulator.scenario.reader import NAME, NAME_TEXT, Reader, show
from emulator.scenario.spec import FaultSpec


def faults(r: Reader, value: Any, duration: float, db: cantools.database.can.Database) -> list[FaultSpec]:
    out: list[FaultSpec] = []
    seen: set[str] = set()
    for i, item in enumerate(r.items(value, ("faults",), "faults")):
        p: Path_ = ("faults", i)
        if not isinstance(item, dict) or "kind" not in item:
            raise r.fail(p, f"{show(item)}: expected a mapping with a kind (emulator faults lists them)")
        kind_name = item["kind"]
        kind = CATALOGUE.get(kind_name) if isinstance(kind_name, str) else None
        if kind is None:
            raise r.fail((*p, "kind"), f"{show(kind_name)}: expected a fault kind ({', '.join(CATALOGUE)})")
        allowed = ("id", "kind", "start", "end", *(q.name for q in kind.params))
        m = r.mapping(item, p, allowed)
        fid = r.text(m.get("id", f"{kind.name}-{i}"), (*p, "id"), NAME, f"an id of {NAME_TEXT}")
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
            kind.build(given, lambda name: message_target(db, name))
        except FaultError as exc:
            key, _, rest = str(exc).partition(": ")
            if key in given:  # the path names the parameter: say it once
                raise r.fail((*p, key), rest) from None
            raise r.fail(p, str(exc)) from None
        out.append(FaultSpec(fid, kind.name, start, end, given, r.doc.line(p)))
    return out
