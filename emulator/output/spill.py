"""An append-only table that keeps a run's rows in fixed memory: full chunks go to a temporary file.

A recording of a soak run (hours of 10 ms frames, ~9 frames on the bus each)
would not fit in memory as Python objects. :class:`SpillTable` takes rows as
tuples of one numpy dtype's fields (appending a tuple costs the loop next to
nothing); each full chunk becomes a numpy block appended to an unlinked
temporary file. Reading maps the file; a reader that goes through it block
by block calls :meth:`SpillTable.release` after each, which gives the pages
read back to the page cache, so the resident memory stays flat however long
the run. A table shorter than a chunk never touches the disk.
"""

from __future__ import annotations

import contextlib
import mmap
import tempfile
from typing import IO

import numpy as np

#: Rows per chunk kept in memory.
CHUNK_ROWS = 8192


class SpillTable:
    """Rows of ``dtype``, appended as tuples; read back whole (:meth:`array`) once complete."""

    def __init__(self, dtype: np.dtype, chunk_rows: int | None = None) -> None:
        self.dtype = np.dtype(dtype)
        self.chunk_rows = CHUNK_ROWS if chunk_rows is None else chunk_rows
        self._pending: list[tuple] = []
        self._n_file = 0
        self._file: IO[bytes] | None = None
        self._map: np.ndarray | None = None
        self._mm: mmap.mmap | None = None
        self._whole: np.ndarray | None = None

    def __len__(self) -> int:
        return self._n_file + len(self._pending)

    def append(self, row: tuple) -> None:
        if len(self._pending) >= self.chunk_rows:
            self._spill()
        self._pending.append(row)
        self._whole = None

    @property
    def last(self) -> tuple:
        """The newest row (it can be replaced until the next append: :meth:`replace_last`)."""
        if not self._pending:
            raise IndexError("no row can be changed: the table is empty or was read")
        return self._pending[-1]

    def replace_last(self, row: tuple) -> None:
        self.last  # noqa: B018 (raises if there is none)
        self._pending[-1] = row
        self._whole = None

    def clear(self) -> None:
        """Drop every row."""
        self._pending.clear()
        self._n_file = 0
        self._map = self._whole = self._mm = None
        if self._file is not None:
            self._file.truncate(0)
            self._file.seek(0)

    def array(self) -> np.ndarray:
        """Every row, read-only: in memory for a table shorter than a chunk, else the file mapped (the
        rows not yet written go to it first, and can no longer be replaced)."""
        if self._file is None:
            if self._whole is None:
                self._whole = np.array(self._pending, dtype=self.dtype)
                self._whole.flags.writeable = False
            return self._whole
        if self._pending:
            self._spill()
        if not self._n_file:
            return np.zeros(0, dtype=self.dtype)
        if self._map is None:
            self._file.flush()
            size = self._n_file * self.dtype.itemsize
            self._mm = mmap.mmap(self._file.fileno(), size, access=mmap.ACCESS_READ)
            self._map = np.frombuffer(self._mm, dtype=self.dtype, count=self._n_file)
        return self._map

    def release(self) -> None:
        """Drop the pages read so far from this process's memory (they stay in the page cache; reading them
        again maps them back). A no-op for a table in memory."""
        if self._mm is not None:
            self._mm.madvise(mmap.MADV_DONTNEED)

    def __getstate__(self) -> dict:
        """Pickled (a campaign case's recording sent back from a worker): every row, by value."""
        return {"dtype": self.dtype, "chunk_rows": self.chunk_rows, "rows": np.array(self.array())}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["dtype"], state["chunk_rows"])
        rows = state["rows"]
        if len(rows):
            self._write(rows)

    def close(self) -> None:
        self._map = self._whole = None
        if self._mm is not None:
            with contextlib.suppress(BufferError):  # an array read from it is still alive: the GC closes it
                self._mm.close()
            self._mm = None
        if self._file is not None:
            self._file.close()
            self._file = None

    def _spill(self) -> None:
        self._write(np.array(self._pending, dtype=self.dtype))
        self._pending.clear()

    def _write(self, block: np.ndarray) -> None:
        if self._file is None:
            self._file = tempfile.TemporaryFile(prefix="emulator-recording-")  # noqa: SIM115 (closed by close)
        self._file.seek(0, 2)
        self._file.write(block.tobytes())
        self._n_file += len(block)
        self._map = self._whole = self._mm = None
