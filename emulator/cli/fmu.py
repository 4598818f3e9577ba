"""``emulator fmu``: the plant as an FMI 2.0 co-simulation FMU, built with pythonfmu (docs/fmu.md)."""

from __future__ import annotations

import argparse
import importlib
import shutil
import tempfile
from pathlib import Path

from emulator.cli.commands import help_of
from emulator.cli.vehicle_args import add_vehicle_arguments, vehicle_from_namespace
from emulator.model import parameters
from emulator.output.files import check_output_file

#: The slave class of the FMU, and so its model identifier and the name of its library.
MODEL_IDENTIFIER = "BrakePlant"
#: Per FMI version: the packer (module with FmuBuilder, pip name) and the package's slave class.
VERSIONS = {
    "2": ("pythonfmu.builder", "pythonfmu>=0.7", "emulator.runner.fmu_slave", "BrakePlantSlave"),
    "3": ("pythonfmu3.builder", "pythonfmu3>=0.3", "emulator.runner.fmu3_slave", "BrakePlantSlave3"),
}
#: pythonfmu3's packer finds the slave class by a base named Fmi3Slave in its ``class`` line.
NAMED_BASE = {"2": ("", ""), "3": ("from pythonfmu3 import Fmi3Slave\n", ", Fmi3Slave")}
#: The module the packer packs: a subclass of the package's slave, with the options' defaults.
SCRIPT = '''"""The virtual air-brake ECU's plant (emulator {version}), built by `emulator fmu`: it runs
where Python and the emulator package are installed (docs/fmu.md)."""

{extra_import}from {module} import {base}


class {name}({base}{extra_base}):
    DEFAULTS = {defaults!r}
'''


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fmu",
        help=help_of("fmu"),
        description="Packs the air brake, the modulators and the vehicle as an FMI 2.0 (pythonfmu) or, "
        "with --fmi 3, FMI 3.0 (pythonfmu3) co-simulation FMU: inputs the pedal and per wheel the command "
        "bits and pressure setpoint, outputs every sensor the DBC carries and the truth, parameters v0, "
        "vehicle, road. The vehicle options give the parameters' start values. The FMU runs where Python "
        "and this package are installed.",
    )
    p.add_argument("--out", required=True, metavar="PATH.fmu", help="the FMU to write")
    p.add_argument(
        "--fmi",
        choices=tuple(VERSIONS),
        default="2",
        help="FMI 2.0 (default; pythonfmu) or 3.0 (pythonfmu3) co-simulation",
    )
    p.add_argument(
        "--params",
        metavar="FILE",
        help="the model's parameter set (TOML), packed into the FMU (default: the bundled kulesza2010)",
    )
    add_vehicle_arguments(p, "the start values of the FMU's parameters (default: the loaded truck standing)")
    p.set_defaults(func=_do_fmu)


def _do_fmu(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if out.suffix != ".fmu":
        raise ValueError(f"--out {out}: an FMU's file name ends in .fmu")
    check_output_file(str(out), "--out")
    if args.params is not None:
        parameters.load(args.params)  # refused here, by name, not when a tool instantiates the FMU
    setup = vehicle_from_namespace(args)  # checked the same way
    builder, requirement, module, base = VERSIONS[args.fmi]
    try:
        fmu_builder = importlib.import_module(builder).FmuBuilder
    except ImportError:
        packer = requirement.split(">")[0]
        wanted = f"emulator fmu --fmi {args.fmi} needs {packer}"
        raise ValueError(f"{wanted}: pip install '{requirement}'") from None
    from emulator import __version__
    from emulator.runner.fmu_interface import PARAMS_RESOURCE

    defaults = {
        "v0_kmh": setup.v0_kmh,
        "vehicle": args.vehicle or "truck-4x2-loaded",
        "road": args.road_left or args.road or "dry",
        "road_right": args.road_right or "",
        "grade_pct": setup.grade_pct,
    }
    with tempfile.TemporaryDirectory(prefix="emulator-fmu-") as tmp:
        script = Path(tmp) / f"{MODEL_IDENTIFIER}.py"
        extra_import, extra_base = NAMED_BASE[args.fmi]
        fields = {"version": __version__, "module": module, "base": base, "name": MODEL_IDENTIFIER}
        fields |= {"extra_import": extra_import, "extra_base": extra_base}
        script.write_text(SCRIPT.format(defaults=defaults, **fields))
        project = []
        if args.params is not None:
            packed = Path(tmp) / "resources" / PARAMS_RESOURCE
            packed.parent.mkdir()
            shutil.copyfile(args.params, packed)
            project.append(packed)
        options = {"needsExecutionTool": "true"} if args.fmi == "2" else {}
        made = Path(tmp) / "built"  # (pythonfmu3 takes a folder only: both write there, then it moves)
        built = fmu_builder.build_FMU(script, dest=made, project_files=project, **options)
        shutil.move(built, out)
        built = out
    print(
        f"wrote {built}: FMI {args.fmi}.0 co-simulation, model {MODEL_IDENTIFIER}; communication step: a "
        "whole number of 10 ms frames"
    )
    return 0
