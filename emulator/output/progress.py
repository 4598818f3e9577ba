"""Progress bars of the long commands: on a terminal only, and only for what takes a while."""

from __future__ import annotations

from typing import Any

from tqdm import tqdm

#: A bar shows once its work has taken this long [s]: a quick run prints nothing.
DELAY_S = 1.0


def bar(iterable: Any = None, **kwargs: Any) -> tqdm:
    """A tqdm bar on stderr that stays off when stderr is not a terminal (a pipe, a CI log: no
    carriage-return updates there) and shows after DELAY_S, gone when done; ``kwargs`` as tqdm's."""
    options: dict[str, Any] = {"delay": DELAY_S, "leave": False, "disable": None}
    return tqdm(iterable, **(options | kwargs))
