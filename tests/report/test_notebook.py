"""notebooks/analysis.ipynb runs clean against a synthetic sweep."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
pytest.importorskip("nbclient")  # scripts/execute_notebook.py runs the kernel with it

NOTEBOOK = Path(__file__).resolve().parents[2] / "notebooks" / "analysis.ipynb"
sys.path.insert(0, str(NOTEBOOK.parents[1] / "scripts"))
try:
    from execute_notebook import execute, main
finally:
    sys.path.pop(0)


def test_notebook_executes(clean_sweep):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "strip outputs"
    nb.cells.append(nbformat.v4.new_code_cell("import sys; print(sys.executable)"))
    execute(nb, clean_sweep.path, timeout=120)
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) == 3  # Figures 4, 5, 6
    tables = [o["data"]["text/markdown"] for o in outputs if "text/markdown" in o.get("data", {})]
    assert len(tables) == 2 and "| free |" in tables[0] and "| symmetric |" in tables[0]
    assert "## F1: each augmentation moves the body its way" in tables[1]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "4 run(s) loaded" in text
    # the kernel is the interpreter running the tests (the venv's), so it sees this morph_rl
    assert text.strip().splitlines()[-1] == sys.executable


def test_the_notebook_is_executed_into_the_sweeps_report(clean_sweep, tmp_path):
    before = os.environ.get("MORPH_RL_SWEEP_DIR")
    out = tmp_path / "analysis.ipynb"
    assert main([str(clean_sweep.path), "--out", str(out)]) == 0
    executed = nbformat.read(out, as_version=4)
    outputs = [o for c in executed.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 3
    # the template in notebooks/ keeps no outputs
    source = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in source.cells if c.cell_type == "code")
    # the sweep was set for the notebook's kernel only
    assert os.environ.get("MORPH_RL_SWEEP_DIR") == before
    with pytest.raises(SystemExit):
        main([str(tmp_path / "no_such_sweep")])
