"""``emulator fmu``: the plant as an FMI 2.0 co-simulation FMU, built with pythonfmu (docs/fmu.md)."""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

from emulator.cli.commands import help_of
from emulator.cli.vehicle_args import add_vehicle_arguments, vehicle_from_namespace
from emulator.model import parameters
from emulator.output.files import check_output_file

#: The slave class of the FMU, and so its model identifier and the name of its library.
MODEL_IDENTIFIER = "BrakePlant"
#: The module pythonfmu packs: a subclass of the package's slave, with the options' defaults.
SCRIPT = '''"""The virtual air-brake ECU's plant (emulator {version}), built by `emulator fmu`: it runs
where Python and the emulator package are installed (docs/fmu.md)."""

from emulator.runner.fmu_slave import BrakePlantSlave


class {name}(BrakePlantSlave):
    DEFAULTS = {defaults!r}
'''


def add_subparser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "fmu",
        help=help_of("fmu"),
        description="Packs the air brake, the modulators and the vehicle as an FMI 2.0 co-simulation FMU "
        "(pythonfmu): inputs the pedal and per wheel the command bits and pressure setpoint, outputs every "
        "sensor the DBC carries and the truth, parameters v0, vehicle, road. The vehicle options give the "
        "parameters' start values. The FMU runs where Python and this package are installed.",
    )
    p.add_argument("--out", required=True, metavar="PATH.fmu", help="the FMU to write")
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
    try:
        from pythonfmu.builder import FmuBuilder
    except ImportError:
        raise ValueError("emulator fmu needs pythonfmu: pip install 'pythonfmu>=0.7'") from None
    from emulator import __version__
    from emulator.runner.fmu_slave import PARAMS_RESOURCE

    defaults = {
        "v0_kmh": setup.v0_kmh,
        "vehicle": args.vehicle or "truck-4x2-loaded",
        "road": args.road_left or args.road or "dry",
        "road_right": args.road_right or "",
        "grade_pct": setup.grade_pct,
    }
    with tempfile.TemporaryDirectory(prefix="emulator-fmu-") as tmp:
        script = Path(tmp) / f"{MODEL_IDENTIFIER}.py"
        script.write_text(SCRIPT.format(version=__version__, name=MODEL_IDENTIFIER, defaults=defaults))
        project = []
        if args.params is not None:
            packed = Path(tmp) / "resources" / PARAMS_RESOURCE
            packed.parent.mkdir()
            shutil.copyfile(args.params, packed)
            project.append(packed)
        built = FmuBuilder.build_FMU(script, dest=out, project_files=project, needsExecutionTool="true")
    print(
        f"wrote {built}: FMI 2.0 co-simulation, model {MODEL_IDENTIFIER}; communication step: a whole "
        f"number of 10 ms frames"
    )
    return 0
