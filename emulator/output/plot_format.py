"""Figure formats by suffix, checked before a run starts (without importing matplotlib)."""

from __future__ import annotations

from pathlib import Path

#: What matplotlib writes here (Agg, and its vector backends).
FORMATS = ("png", "jpg", "jpeg", "svg", "pdf")


def plot_format(path: str | Path, option: str = "--plot") -> str:
    """The format ``path``'s suffix names; a missing or unknown suffix is refused, naming the option."""
    suffix = Path(path).suffix.lower().removeprefix(".")
    if suffix not in FORMATS:
        given = f"suffix .{suffix}" if suffix else "no suffix"
        raise ValueError(f"{option} {path}: {given}; expected one of {', '.join('.' + f for f in FORMATS)}")
    return suffix
