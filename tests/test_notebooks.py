"""The notebooks run top to bottom (fast mode) and are committed without outputs."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from sdp_drake.browser import meshcat_payload

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
# the Meshcat recordings each notebook writes under out/
RECORDINGS = {"02_closed_loop_sdp": ["02_sdp.html"], "03_skill_analysis": ["03_skill_plan.html"]}

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_the_three_notebooks_exist():
    assert [p.name for p in NOTEBOOKS] == ["01_build_a_station.ipynb", "02_closed_loop_sdp.ipynb",
                                           "03_skill_analysis.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_committed_without_outputs(path: Path):
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_runs_top_to_bottom(path: Path, tmp_path: Path, monkeypatch):
    monkeypatch.setenv("SDP_NOTEBOOK_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    nb = nbformat.read(path, as_version=4)
    # run in a scratch folder so the notebooks' outputs (out/) stay out of the tree
    NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type in ("display_data", "execute_result") and ("image/png" in o.data or "image/svg+xml" in o.data)]
    assert images, "a notebook of this project shows at least one figure"
    for name in RECORDINGS.get(path.stem, []):
        payload = meshcat_payload(tmp_path / "out" / name)
        assert b"animation" in payload and b"red_block" in payload, f"{name}: no recorded animation of the scene"
