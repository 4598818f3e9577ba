"""The Python examples of the docs run as written (they rot silently otherwise)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import REPO

#: The docs whose ```python blocks are whole programs (bus.md's is a fragment of a client).
RUNNABLE = ["docs/simulate.md"]


def _blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


@pytest.mark.parametrize("doc", RUNNABLE)
def test_each_python_example_runs(doc, tmp_path):
    blocks = _blocks(REPO / doc)
    assert blocks, f"{doc} has no Python example"
    for n, code in enumerate(blocks):
        script = tmp_path / f"example{n}.py"
        script.write_text(code)
        r = subprocess.run(
            [sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path, timeout=300
        )
        assert r.returncode == 0, f"{doc}, example {n}:\n{code}\n{r.stderr[-2000:]}"


def test_the_scenario_docs_count_the_bundled_files():
    """Defect 16: docs/scenarios.md said 25 files where there were 26."""
    said = re.search(
        r"All of `scenarios/\*\.yaml` pass \(`make test` runs them\), (\d+) files",
        (REPO / "docs" / "scenarios.md").read_text(),
    )
    assert said is not None and int(said[1]) == len(list((REPO / "scenarios").glob("*.yaml")))


def test_each_live_timing_figure_says_its_conditions_and_a_command_that_runs():
    """Defect 12: a p99 without the bus, the machine's steal or the command could not be reproduced."""
    import shlex

    from emulator.cli.main import build_parser

    text = (REPO / "docs" / "benchmarks.md").read_text()  # (the README's speed table points there)
    assert "docs/benchmarks.md#live-timing-and-what-moves-it" in (REPO / "README.md").read_text()
    table = text.split("## Live timing, and what moves it", 1)[1].split("\n\n")[2]
    rows = [r for r in table.splitlines()[2:] if r.startswith("|")]
    buses = {r.split("|")[1].strip() for r in rows}
    assert {"embedded (`virtual`)", "udp_multicast"} <= buses
    parser = build_parser(["run"])
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert "steal" in cells[1], row  # the conditions name the hypervisor's share
        command = re.fullmatch(r"`emulator (run [^`]+)`", cells[5])
        if command is not None:  # (rows that repeat the one above say "the same")
            parser.parse_args(shlex.split(command[1]))
        else:
            assert cells[5].startswith("the same"), row
