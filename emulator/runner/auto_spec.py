"""The command line's "auto | none | number" options (--cpu, --rt-priority, --cpu-dma-latency): one parser."""

from __future__ import annotations

#: What :func:`parse` returns for ``auto``: the option's own default, decided by its caller.
AUTO = "auto"


def parse(spec: str, option: str, number: str) -> str | int | None:
    """``spec`` as :data:`AUTO`, None (``none``) or an int; ValueError naming ``option`` and what it takes
    (``number``: what the number is, as "a CPU number" or "microseconds")."""
    if spec == "none":
        return None
    if spec == AUTO:
        return AUTO
    try:
        return int(spec)
    except ValueError:
        raise ValueError(f"{option} {spec!r}: expected auto, none or {number}") from None
