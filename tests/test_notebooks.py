"""Every notebook under notebooks/ runs top to bottom in a fresh kernel without an error.

Notebooks 01-03 end with a cell of assertions on what they print and plot, so a notebook that
runs but shows something else fails here too.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))
#: Seconds one cell may run (the slowest, the first contour fit, compiles for about 20 s).
CELL_TIMEOUT_S = 240


def test_there_are_four_notebooks():
    assert [p.stem[:2] for p in NOTEBOOKS] == ["01", "02", "03", "04"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, cell.source[:60]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_configures_jtongue_and_ends_with_checks(path):
    # Importing jtongue leaves JAX in float32: each notebook switches float64 on right after
    # its imports; the tours (01-03) end with their checks.
    nb = nbformat.read(path, as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "code").source
    assert "\njtongue.configure()" in first, path.name
    if path.stem[:2] != "04":  # 04 asserts as it goes, next to each widget action
        last = nb.cells[-1]
        assert last.cell_type == "code" and last.source.count("assert ") >= 5, path.name


def _execute(nb, folder: Path) -> None:
    """Run ``nb`` in a fresh kernel working in ``folder``; raise on the first failing cell."""
    # The kernel "python3" starts with this interpreter (jupyter_client substitutes
    # sys.executable for "python"), so it sees the same installed packages.  MPLBACKEND is
    # dropped so that the kernel uses its inline backend.
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    client = nbclient.NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(folder)}})
    client.execute(env=env)  # raises CellExecutionError naming the failing cell
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert errors == []


def test_a_failing_check_fails_the_run(tmp_path):
    nb = nbformat.v4.new_notebook(cells=[
        nbformat.v4.new_code_cell("x = 1"),
        nbformat.v4.new_code_cell('assert x == 2, "planted check"'),
        nbformat.v4.new_code_cell("print('not reached')"),
    ])
    with pytest.raises(nbclient.exceptions.CellExecutionError, match="planted check"):
        _execute(nb, tmp_path)
    assert nb.cells[2].outputs == []


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs_top_to_bottom(path, tmp_path):
    _execute(nbformat.read(path, as_version=4), tmp_path)
