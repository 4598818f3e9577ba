"""What a command imports before it works: no subcommand for --help, no heavy library a run does not use.

python-can imports asammdf (0.7 s here) for its MF4 support, matplotlib takes 0.3 s and Dask more;
the command line brings each in only where it is used (docs/benchmarks.md, session 18).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from helpers import REPO

HEAVY = ("asammdf", "matplotlib", "distributed", "dask")


def _imported_by(code: str) -> set[str]:
    """The top-level packages a fresh interpreter has imported after running ``code`` (not those held
    off by a None in sys.modules, as emulator.output.mf4 holds asammdf off)."""
    listed = "sorted({m.split('.')[0] for m, v in sys.modules.items() if v is not None})"
    probe = f"{code}\nimport json, sys\nprint(json.dumps({listed}))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=REPO, check=True)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_importing_the_command_line_imports_no_subcommand_nor_a_heavy_library():
    loaded = _imported_by("import emulator.cli.main")
    assert not loaded & {*HEAVY, "can", "cantools", "numba", "scipy"}, loaded & {*HEAVY, "can", "numba"}


def test_help_builds_its_parser_without_importing_a_subcommand():
    loaded = _imported_by(
        "from emulator.cli.main import build_parser\nimport contextlib, io\n"
        "with contextlib.redirect_stdout(io.StringIO()), contextlib.suppress(SystemExit):\n"
        "    build_parser([]).parse_args(['--help'])"
    )
    assert not loaded & {*HEAVY, "can", "numba"}


@pytest.mark.parametrize(("plot", "expected"), [(False, set()), (True, {"matplotlib"})], ids=["csv", "plot"])
def test_simulates_path_imports_neither_asammdf_nor_matplotlib_unless_plotting_nor_dask(
    tmp_path, plot, expected
):
    args = ["simulate", "--pedal", "0:50", "--duration", "0.1", "--csv", str(tmp_path / "a.csv")]
    if plot:
        args += ["--plot", str(tmp_path / "a.png")]
    loaded = _imported_by(
        "import sys\nfrom emulator.output import mf4\nmf4.defer()\nfrom emulator.cli.main import main\n"
        f"assert main({args!r}) == 0"
    )
    assert loaded & set(HEAVY) == expected


def test_an_mf4_log_still_gets_asammdf(tmp_path):
    """Hidden from python-can's import, asammdf comes in when an .mf4 log is written."""
    log = tmp_path / "r.mf4"
    loaded = _imported_by(
        "from emulator.output import mf4\nmf4.defer()\nfrom emulator.cli.main import main\n"
        f"assert main(['run', '--interface', 'virtual', '--duration', '0.05', '--log', {str(log)!r}]) == 0"
    )
    assert "asammdf" in loaded and log.stat().st_size > 0
