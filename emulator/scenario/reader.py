"""Typed access to a scenario or campaign document, with errors that name the file, line and key.

Every check raises :class:`~emulator.scenario.document.ScenarioError` with
``file:line: key.path: value: expected ...`` before anything runs.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from emulator.scenario.document import Document, Path_, ScenarioError

#: Names and ids: letters, digits, _ . - (not starting with a punctuation mark).
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
NAME_TEXT = "letters, digits, _ . -"


class Reader:
    """Typed access to the document with errors that say where."""

    def __init__(self, doc: Document) -> None:
        self.doc = doc

    def fail(self, path: Path_, message: str) -> ScenarioError:
        return self.doc.error(path, message)

    def mapping(self, value: Any, path: Path_, allowed: tuple[str, ...]) -> dict[str, Any]:
        if not isinstance(value, dict):
            raise self.fail(path, f"{show(value)}: expected a mapping with keys {', '.join(allowed)}")
        for key in value:
            if key not in allowed:
                raise self.fail((*path, key), f"unknown key (expected one of {', '.join(allowed)})")
        return value

    def any_mapping(self, value: Any, path: Path_, what: str) -> dict[str, Any]:
        """A mapping with keys of the caller's choosing (checked by the caller)."""
        if not isinstance(value, dict):
            raise self.fail(path, f"{show(value)}: expected a mapping of {what}")
        return value

    def required(self, m: dict[str, Any], key: str, path: Path_) -> Any:
        if key not in m:
            raise self.fail(path, f"missing key {key!r}")
        return m[key]

    def number(
        self,
        value: Any,
        path: Path_,
        *,
        low: float | None = None,
        high: float | None = None,
        unit: str = "",
        strict_low: bool = False,
    ) -> float:
        what = "a number"
        if low is not None:
            what += f" {'>' if strict_low else '>='} {low:g}"
        if high is not None:
            what += f" {'and ' if low is not None else ''}<= {high:g}"
        what += f" {unit}" if unit else ""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.fail(path, f"{show(value)}: expected {what}")
        x = float(value)
        too_low = low is not None and (x <= low if strict_low else x < low)
        if too_low or (high is not None and x > high) or x != x:
            raise self.fail(path, f"{show(value)}: expected {what}")
        return x

    def text(self, value: Any, path: Path_, pattern: re.Pattern | None = None, what: str = "a string") -> str:
        if (
            not isinstance(value, str)
            or not value.strip()
            or (pattern is not None and not pattern.match(value))
        ):
            raise self.fail(path, f"{show(value)}: expected {what}")
        return value

    def choice(self, value: Any, path: Path_, choices: tuple[str, ...]) -> str:
        if value not in choices:
            raise self.fail(path, f"{show(value)}: expected one of {', '.join(choices)}")
        return value

    def items(self, value: Any, path: Path_, what: str) -> list[Any]:
        if not isinstance(value, list):
            raise self.fail(path, f"{show(value)}: expected a list of {what}")
        return value

    def file(self, value: Any, path: Path_) -> Path:
        name = self.text(value, path, what="a file name")
        p = self.doc.relative(name)
        if not p.is_file():
            raise self.fail(path, f"{name!r}: no such file ({p})")
        return p

    def window(self, value: Any, path: Path_, duration: float) -> tuple[float, float]:
        """``[from, to]`` within the run [s]."""
        items = self.items(value, path, "two times [from, to]")
        if len(items) != 2:
            raise self.fail(path, f"{show(value)}: expected two times [from, to]")
        t0 = self.number(items[0], (*path, 0), low=0, high=duration, unit="s")
        t1 = self.number(items[1], (*path, 1), low=t0, high=duration, unit="s")
        return t0, t1

    def wrapped(self, path: Path_, exc: Exception) -> ScenarioError:
        """``exc`` (a parser's message that names no place) at ``path``."""
        return ScenarioError(f"{self.doc.file}:{self.doc.line(path)}: {exc}")


def show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
