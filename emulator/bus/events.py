"""What the ECU has to say while it runs (control frames taken or refused, solver errors).

Bounded, so that a babbling sender cannot grow it without end, and handed on
to a sink that must not block (the real-time loop prints from a thread of its own).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

MAX_LINES = 1000


@dataclass
class EventLog:
    """The last ``max_lines`` lines, how many there were in all, and an optional sink for each."""

    max_lines: int = MAX_LINES
    sink: Callable[[str], None] | None = None
    total: int = 0
    _lines: deque[str] = field(init=False)

    def __post_init__(self) -> None:
        self._lines = deque(maxlen=self.max_lines)

    def append(self, line: str) -> None:
        self._lines.append(line)
        self.total += 1
        if self.sink is not None:
            self.sink(line)

    def __iter__(self) -> Iterator[str]:
        return iter(self._lines)

    def __len__(self) -> int:
        return len(self._lines)
