"""The compiled ``%.6f`` writer gives Python's text to the byte, and hands ties back to Python."""

from __future__ import annotations

import numpy as np
import pytest

from emulator.output import fixed_point


def _python(prefixes, values) -> str:
    """The reference: Python's own formatting of each value."""
    rows = zip(prefixes, values, strict=True)
    return "".join(p + "".join(f",{x:.6f}" for x in row) + "\r\n" for p, row in rows)


@pytest.mark.parametrize("seed", range(5))
def test_random_values_as_python_writes_them(seed):
    rng = np.random.default_rng(seed)
    scale = 10.0 ** rng.integers(-8, 6)
    values = rng.normal(0, scale, size=(300, 17))
    prefixes = [f"{k * 0.01:g}" for k in range(300)]
    assert fixed_point.text(prefixes, values) == _python(prefixes, values)


def test_edge_values():
    values = np.array(
        [
            [
                0.0,
                -0.0,
                -1e-9,
                1e-9,
                4.999e-7,
                5.001e-7,
                123456.789,
                800.0,
                0.0078125,
                799.9999995,
                1e13,
                np.nan,
                np.inf,
                -np.inf,
            ]
        ]
    )
    assert fixed_point.text(["t"], values) == _python(["t"], values)


def test_ties_and_non_finite_values_are_left_to_python():
    out = np.empty(1000, dtype=np.uint8)
    ptr = np.zeros(2, dtype=np.int64)
    for x in (0.0078125, 799.9999995, np.nan, np.inf, 1e13):  # an exact tie, a near one, and the rest
        assert fixed_point.rows(np.zeros(0, dtype=np.uint8), ptr, np.array([[x]]), 44, out) == -1
    assert fixed_point.rows(np.zeros(0, dtype=np.uint8), ptr, np.array([[1.25]]), 44, out) > 0
