"""The Python examples of the docs run as written (they rot silently otherwise)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import REPO

#: The docs whose ```python blocks are whole programs (the README's is a fragment of a client).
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
