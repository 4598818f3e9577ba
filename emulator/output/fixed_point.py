"""Numbers as ``%.6f`` text, a chunk of rows at a time, in compiled code.

Python formats a float in about 130 ns; a trace has tens of thousands of
values a second of simulated time. :func:`rows` writes the same characters
as ``"%.6f" % x`` for each value, from the value scaled to an integer count
of millionths, in a few nanoseconds. Where that integer could differ from
the correctly rounded decimal (a value within a few units in the last place
of a tie, and NaN, infinities or values too large for the integer), it says
so and the caller formats that chunk with Python instead.
"""

from __future__ import annotations

import numpy as np

from emulator.kernel import kernel

DECIMALS = 6
SCALE = 10**DECIMALS
#: Beyond this magnitude the scaled value no longer fits exactly in an integer of 53 bits.
LIMIT = 2.0**52 / SCALE
EPS = 2.220446049250313e-16


@kernel
def _digits(out, pos: int, n: int, width: int) -> int:
    """Write the ``width`` last decimal digits of ``n`` >= 0 (zero-padded when width > 0; all its digits
    when width == 0) at ``out[pos:]``; returns the new position."""
    if width == 0:
        width = 1
        m = n
        while m >= 10:
            m //= 10
            width += 1
    for k in range(width - 1, -1, -1):
        out[pos + k] = 48 + n % 10
        n //= 10
    return pos + width


@kernel
def rows(prefix, prefix_ptr, values, sep: int, out) -> int:
    """Row i as ``prefix[prefix_ptr[i]:prefix_ptr[i + 1]]`` (text already formatted, such as the time),
    then its ``values`` as ``%.6f``, each preceded by the byte ``sep``, then CR LF; into ``out``
    (uint8). Returns the bytes written, or -1 if a value needs Python's formatting (then ``out`` is
    unusable)."""
    pos = 0
    for i in range(values.shape[0]):
        for k in range(prefix_ptr[i], prefix_ptr[i + 1]):
            out[pos] = prefix[k]
            pos += 1
        for j in range(values.shape[1]):
            x = values[i, j]
            if not abs(x) < LIMIT:  # NaN, infinities, huge values
                return -1
            d = abs(x) * SCALE
            q = np.floor(d + 0.5)
            if abs((d - np.floor(d)) - 0.5) <= 8.0 * EPS * (d + 1.0):  # near a tie: not decidable here
                return -1
            n = int(q)
            out[pos] = sep
            pos += 1
            if x < 0.0 or (x == 0.0 and np.signbit(x)):
                out[pos] = 45  # "-", as printf writes it for any negative value, -0.0 too
                pos += 1
            pos = _digits(out, pos, n // SCALE, 0)
            out[pos] = 46  # "."
            pos = _digits(out, pos + 1, n % SCALE, DECIMALS)
        out[pos] = 13
        out[pos + 1] = 10
        pos += 2
    return pos


def text(prefixes: list[str], values: np.ndarray, sep: str = ",", line_end: str = "\r\n") -> str:
    """Each row: its prefix, then its values as ``sep`` + ``%.6f``; the same text as Python's formatting."""
    pre = [p.encode() for p in prefixes]
    ptr = np.zeros(len(pre) + 1, dtype=np.int64)
    np.cumsum([len(p) for p in pre], out=ptr[1:])
    values = np.ascontiguousarray(values, dtype=np.float64)
    if line_end == "\r\n" and len(sep) == 1:
        out = np.empty(
            int(ptr[-1]) + values.shape[0] * (values.shape[1] * (2 + 16 + 1 + DECIMALS) + 2), dtype=np.uint8
        )
        n = rows(np.frombuffer(b"".join(pre), dtype=np.uint8), ptr, values, ord(sep), out)
        if n >= 0:
            return out[:n].tobytes().decode()
    line = sep.join(["%s", *[f"%.{DECIMALS}f"] * values.shape[1]]) + line_end
    cells = [x for p, row in zip(prefixes, values.tolist(), strict=True) for x in (p, *row)]
    return (line * len(prefixes)) % tuple(cells)
