"""What a fault kind takes: its parameters as data, checked the same way from a file or a frame."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

REQUIRED = object()


class FaultError(ValueError):
    """A fault that cannot be built: names the parameter, the value and what was expected."""


@dataclass(frozen=True)
class Param:
    """One parameter of a fault kind.

    ``kind``: "float" (``unit``, bounds ``low``/``high``), "int", "choice" (one of
    ``choices``), or "bool". ``default`` is :data:`REQUIRED` when it must be given.
    """

    name: str
    kind: str
    default: Any = REQUIRED
    low: float | None = None
    high: float | None = None
    choices: tuple[Any, ...] = ()
    unit: str = ""
    doc: str = ""

    def expected(self) -> str:
        if self.kind == "choice":
            return "one of " + ", ".join(str(c) for c in self.choices)
        if self.kind == "bool":
            return "true or false"
        what = "a number" if self.kind == "float" else "an integer"
        if self.low is not None and self.high is not None:
            what += f" from {self._show(self.low)} to {self._show(self.high)}"
        elif self.low is not None:
            what += f" >= {self._show(self.low)}"
        elif self.high is not None:
            what += f" <= {self._show(self.high)}"
        return what + (f" {self.unit}" if self.unit else "")

    def _show(self, x: float) -> str:
        """A bound as a user types it: integers whole (0x1FFFFFFF for identifiers), numbers as %g."""
        if self.kind == "int":
            return f"{int(x):#x}" if x >= 1 << 16 else str(int(x))
        return f"{x:g}"

    def check(self, value: Any) -> Any:
        """``value`` as this parameter's type; :class:`FaultError` if it is not one."""
        bad = FaultError(f"{value!r}: expected {self.expected()}")
        if self.kind == "choice":
            if value not in self.choices:
                raise bad
            return value
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise bad
            return value
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad
        if self.kind == "int":
            if not float(value).is_integer():
                raise bad
            value = int(value)
        else:
            value = float(value)
            if not math.isfinite(value):
                raise bad
        if (self.low is not None and value < self.low) or (self.high is not None and value > self.high):
            raise bad
        return value
