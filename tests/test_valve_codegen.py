"""The foot brake valve's case split is written once: the generated values and gradients are current
and follow the same branches (their values agree exactly on random points of every branch)."""

from __future__ import annotations

import numpy as np

from emulator.model import brake_valve, valve_codegen
from emulator.model.coefficients import K
from emulator.vehicle.setup import VehicleSetup


def test_the_generated_branches_are_current():
    assert valve_codegen.TARGET.read_text() == valve_codegen.source(), (
        "emulator/model/valve_branches.py is stale: run python -m emulator.model.valve_codegen"
    )


def test_each_specialisation_keeps_the_other_s_lines_out():
    values = valve_codegen.specialise(valve_codegen.TREE, "v")
    gradients = valve_codegen.specialise(valve_codegen.TREE, "g")
    assert "#@" not in values + gradients
    assert "ZERO5" not in values and "scaled(" not in values  # the right-hand side pays nothing
    assert "def displacements(" in values and "def displacement_gradients(" in gradients
    # Every line shared by both is a line of the one branch tree (if, else, return of the common part).
    shared = [line for line in valve_codegen.TREE.splitlines() if line.strip() and "#@" not in line]
    assert all(line in values and line in gradients for line in shared)


def test_values_of_both_specialisations_agree_on_every_branch(params):
    rng = np.random.default_rng(35)
    c = VehicleSetup().coefficients(params)
    pa, ps = c[K.PA], 901325.0
    stuck = c.copy()
    stuck[K.Y2_FIXED_ON], stuck[K.Y2_FIXED] = 1.0, 0.5e-3
    for cc in (c, stuck):
        for _ in range(2000):
            yh = rng.uniform(0.0, 0.022)
            p = rng.uniform(pa, ps, size=5)
            y1, y2 = brake_valve.displacements(yh, *p, cc)
            g1, g2, *_ = brake_valve.displacement_gradients(yh, *p, cc)
            assert (y1, y2) == (g1, g2)
