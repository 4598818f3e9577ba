"""Command-line options for the vehicle around the brake, shared by ``simulate``, ``run`` and ``demo``."""

from __future__ import annotations

import argparse

from emulator.vehicle import parameters as vparams
from emulator.vehicle.setup import VehicleSetup

SURFACES = tuple(vparams.surfaces())
#: The options of :func:`add_vehicle_arguments`, as namespace attributes.
OPTIONS = ("vehicle", "road", "road_left", "road_right", "v0_kmh", "grade_pct")


def add_vehicle_arguments(
    p: argparse.ArgumentParser, description: str, engine: bool = False
) -> argparse._ArgumentGroup:
    """The vehicle's options; with ``engine``, ``--engine`` too (the accelerator comes from the bus)."""
    veh = p.add_argument_group("vehicle", description)
    veh.add_argument(
        "--vehicle",
        metavar="SET",
        help="a vehicle set: truck-4x2-loaded (default), truck-4x2-unloaded, or a .toml file",
    )
    veh.add_argument(
        "--road", metavar="SURFACE", help=f"the road under both sides: {', '.join(SURFACES)} (default dry)"
    )
    veh.add_argument("--road-left", metavar="SURFACE", help="the road under the left wheels (split-mu)")
    veh.add_argument("--road-right", metavar="SURFACE", help="the road under the right wheels (split-mu)")
    veh.add_argument("--v0-kmh", type=float, metavar="V", help="initial speed [km/h] (default 0: standing)")
    veh.add_argument("--grade-pct", type=float, metavar="G", help="road grade [%%], uphill positive")
    if engine:
        veh.add_argument(
            "--engine",
            action="store_true",
            help="the engine runs: DRIVER_INPUT's accelerator drives the rear wheels through a 12-speed "
            "automated gearbox (docs/model.md, The drive); default off, the truck coasts",
        )
    return veh


def given(args: argparse.Namespace) -> bool:
    """Whether any vehicle option was given."""
    return any(getattr(args, k, None) is not None for k in OPTIONS)


def vehicle_from_namespace(args: argparse.Namespace) -> VehicleSetup:
    """The vehicle the options describe (default: the loaded truck standing on a dry road)."""
    if args.road is not None and (args.road_left or args.road_right):
        raise ValueError("--road names both sides: give it, or --road-left and --road-right, not both")
    left = args.road_left or args.road or vparams.DEFAULT_SURFACE
    right = args.road_right or args.road or vparams.DEFAULT_SURFACE
    vehicle = vparams.load_vehicle(args.vehicle or vparams.DEFAULT_VEHICLE)
    road = vparams.road(left, right)
    return VehicleSetup(
        vehicle,
        road,
        grade_pct=args.grade_pct or 0.0,
        v0_kmh=args.v0_kmh or 0.0,
        engine=bool(getattr(args, "engine", False)),
    )
