"""The valve algebra (31)-(46): rest, lap, push-through, and the correction of [A-5]."""

from __future__ import annotations

import numpy as np
import pytest

from emulator.model import brake_valve, relay_valve
from emulator.model.coefficients import K
from emulator.vehicle.setup import VehicleSetup


@pytest.fixture(scope="module")
def c(params):
    return VehicleSetup().coefficients(params)


def test_at_rest_both_exhausts_open_inlets_closed(c):
    pa, ps = c[K.PA], 901325.0
    y1, y2 = brake_valve.displacements(0.0, ps, pa, pa, ps, pa, c)
    assert (y1, y2) == (0.0, 0.0)
    assert brake_valve.openings(y1, y2, c) == (1.0, 0.0, 1.0, 0.0)


def test_section1_laps_at_a1_between_exhaust_closing_and_inlet_opening(c, params):
    """For fixed pressures, y1 as yh rises: free (35), then held at a1 (lap), then (36)."""
    ps, p12 = 901325.0, 400e3
    a1 = params.si("brake_valve.a1")
    ys = np.linspace(0.0, 0.02, 2001)
    y1 = np.array([brake_valve.displacements(yh, ps, p12, p12, ps, p12 - 30e3, c)[0] for yh in ys])
    assert np.all(np.diff(y1) >= 0)  # monotone in yh
    assert np.max(np.abs(np.diff(y1))) < 2e-5  # continuous: no jump bigger than the slope allows
    lap = ys[np.isclose(y1, a1, rtol=0, atol=1e-12)]
    # the lap band: from (ch yh - Fs1) = (ch + c1) a1 to (ch yh - Fs1 - Fs3) = (ch + c1 + c3) a1,
    # i.e. ch * width = Fs3 + c3 a1 = F30 + A3 (p11 - p12): the poppet's preload and pressure force
    poppet = params.si("brake_valve.F30") + np.pi * params.si("brake_valve.D3") ** 2 / 4 * (ps - p12)
    assert lap.max() - lap.min() == pytest.approx(poppet / params.si("brake_valve.ch"), abs=2e-5)


def test_push_through_opens_section2_without_pilot(c):
    """Z1 empty: no p12, no p13 pilot; full pedal pushes section 2 open mechanically."""
    pa, ps = c[K.PA], 901325.0
    y1, y2 = brake_valve.displacements(0.02, pa, pa, pa, ps, pa, c)
    assert y1 == pytest.approx(c[K.Q1])
    assert y2 == pytest.approx(c[K.Q1] - c[K.CA3])
    assert brake_valve.openings(y1, y2, c)[3] > 0  # inlet 2 open


def test_push_through_engaged_poppet_holds_its_lap(c):
    """Correction to the restated push-through [A-5] (docs/model.md): with poppet 2 engaged, y2 may
    not fall below a2.

    Choose p22 so that the combined pistons reach poppet 2 (num/den - a3 >= a2)
    but the engaged balance (38) alone would put y2 below a2. The restated model's
    formula then returns y2 < a2 (exhaust open) although it applied the
    poppet's force, which exists only for y2 >= a2: a contradiction. The
    corrected algebra holds y2 = a2 (lap), as (40) does for section 2 alone.
    """
    pa, ps = c[K.PA], 901325.0
    ch, c1, c2, c3, c4 = c[K.CH], c[K.C1], c[K.C2], c[K.C3], c[K.C4]
    a1, a2, a3 = c[K.CA1], c[K.CA2], c[K.CA3]
    yh = 0.02
    found = False
    for p22 in np.linspace(pa, 6e5, 4000):
        fs1, fs2, fs3, fs4 = brake_valve.piston_forces(pa, pa, pa, ps, p22, c)
        num = ch * yh - fs1 - fs2 + c2 * a3 - fs3
        den = ch + c1 + c2 + c3
        engaged = (num - fs4 + c4 * a3) / (den + c4)
        if num / den - a3 >= a2 and engaged - a3 < a2:
            found = True
            y1, y2 = brake_valve.displacements(yh, pa, pa, pa, ps, p22, c)
            assert y2 == pytest.approx(a2, abs=1e-15), p22  # as written, y2 = engaged - a3 < a2
            assert engaged - a3 < a2 - 1e-9
            assert brake_valve.openings(y1, y2, c)[2] == 0.0  # exhaust 2 closed
            break
    assert found and y1 >= a1


def test_relay_exhaust_variants(c):
    pa = c[K.PA]
    yr = relay_valve.displacement(3e5, 3e5 + 500.0, c)
    assert yr < 0
    inlet, exhaust = relay_valve.openings(yr, 3e5, 3e5 + 500.0, c)
    assert inlet == 0.0 and 0.0 < exhaust < 1.0
    switching = c.copy()
    switching[K.RELAY_SWITCHING] = 1.0
    assert relay_valve.openings(yr, 3e5, 3e5 + 500.0, switching) == (0.0, 1.0)
    assert relay_valve.openings(0.0, pa, pa, c) == (0.0, 0.0)
