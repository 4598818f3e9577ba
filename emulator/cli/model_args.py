"""Command-line options for the model's parameters, shared by ``simulate`` and ``run``."""

from __future__ import annotations

import argparse

from emulator.model import parameters
from emulator.model.parameters import ParameterSet


def add_model_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("model parameters")
    g.add_argument("--params", metavar="FILE", help="parameter set (TOML); default: the bundled kulesza2010")
    g.add_argument(
        "--long-pipe-m",
        type=float,
        metavar="M",
        help="length of the four long pipes 5, 6, 8, 9 [m] (paper: 5-10)",
    )
    g.add_argument("--supply-kpa", type=float, metavar="KPA", help="supply pressure of Z1-Z3 [kPa gauge]")
    g.add_argument(
        "--relay-exhaust",
        choices=("proportional", "switching"),
        help="relay valve exhaust: proportional [A-7] (default) or the paper's switch",
    )
    g.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override any parameter, e.g. brake_valve.c1=2700 or 'pipe8_length=7.5 m' "
        "(repeatable; value in the set's unit unless one is given)",
    )
    g.add_argument(
        "--force",
        action="store_true",
        help="accept values outside the model's validity range (e.g. a 12 m long pipe)",
    )


def params_from_namespace(ns: argparse.Namespace) -> ParameterSet:
    """The parameter set the options describe (refused with a ParameterError if invalid)."""
    params = parameters.load(ns.params, force=ns.force)
    overrides: dict[str, object] = {}
    if ns.long_pipe_m is not None:
        for pipe in (5, 6, 8, 9):
            overrides[f"pipes.pipe{pipe}_length"] = f"{ns.long_pipe_m} m"
    if ns.supply_kpa is not None:
        overrides["supply.p_s"] = f"{ns.supply_kpa} kPa"
    if ns.relay_exhaust is not None:
        overrides["relay_valve.exhaust"] = ns.relay_exhaust
    if overrides:
        params = params.with_overrides(overrides, force=ns.force, source="command line")
    if ns.param:
        assigned = parameters.parse_assignments(ns.param)
        params = params.with_overrides(assigned, force=ns.force, source="--param")
    return params
