"""Breakpoint profiles: parsing, refusals, linear interpolation, steps, per-frame sampling."""

from __future__ import annotations

import pytest

from emulator.inputs import profile
from emulator.inputs.profile import ProfileError


def _p(text: str) -> profile.Profile:
    return profile.parse(text, option="--pedal", low=0.0, high=100.0, unit="%")


def test_linear_between_and_held_outside():
    p = _p("0.1:0,0.15:100,2:100,2.05:0")
    assert p.at(0.0) == 0.0
    assert p.at(0.125) == pytest.approx(50.0)
    assert p.at(1.0) == 100.0
    assert p.at(3.0) == 0.0


def test_equal_times_make_a_step():
    p = _p("0:0,1:0,1:80")
    assert p.at(0.999) == 0.0 and p.at(1.0) == 80.0 and p.at(5) == 80.0


def test_per_frame_samples_at_frame_starts():
    p = _p("0:0,0.1:0,0.15:100")
    rows = p.per_frame(17, 0.01)
    assert list(rows[10:16]) == pytest.approx([0, 20, 40, 60, 80, 100])


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "expected breakpoints"),
        ("0:0,,1:5", "expected breakpoints"),
        ("0:0,1-5", "breakpoint 2 '1-5' is not 'seconds:%'"),
        ("0:0,1:abc", "breakpoint 2 '1:abc'"),
        ("0:0,2:10,1:20", "breakpoint 3 '1:20': time 1 s is before the previous breakpoint's 2 s"),
        ("0:0,1:101", "breakpoint 2 '1:101': 101 % is outside 0 to 100 %"),
        ("-1:0", "time must be >= 0 s"),
        ("0:nan", "is not 'seconds:%'"),
    ],
)
def test_bad_profiles_are_refused_naming_the_item(text, fragment):
    with pytest.raises(ProfileError, match="--pedal") as info:
        _p(text)
    assert fragment in str(info.value)
