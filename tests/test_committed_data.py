"""The demonstrations committed under data/: state files of the data recipes, no images, within
the repository's budget (docs/data.md#state-files-demonstrations-without-images)."""

from __future__ import annotations

from pathlib import Path

import h5py
import pytest

from sdp_drake.data_recipe import load_recipe
from sdp_drake.demos import parts_dir
from sdp_drake.state_files import is_state_file, state_file_lengths
from sdp_drake.systems.recipe_run import job_state

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
BUDGET_BYTES = 100 * 2**20


def finished_files() -> list[Path]:
    """The data files not being written (a collection going on leaves FILE.parts beside its file)."""
    return sorted(p for p in DATA.glob("*/*/*.hdf5") if not parts_dir(p).exists())


def test_data_holds_state_files_only_within_the_budget() -> None:
    files = finished_files()
    if not files:
        pytest.skip("no data files")
    total = sum(p.stat().st_size for p in DATA.rglob("*") if p.is_file())
    assert total <= BUDGET_BYTES, f"data/ holds {total / 2**20:.1f} MB"
    for path in files:
        assert is_state_file(path), f"{path} is not a state file (collect --images none)"
        with h5py.File(path) as f:
            names: list[str] = []
            f.visit(names.append)
        assert not [n for n in names if n.endswith("_rgb") or "depth" in n], path
        assert min(state_file_lengths(path)) >= 1


def test_each_data_file_is_its_recipes_job_as_collected_today() -> None:
    files = finished_files()
    if not files:
        pytest.skip("no data files")
    for recipe_dir in sorted({p.parents[1] for p in files}):
        recipe = load_recipe(REPO / "configs" / "data" / f"{recipe_dir.name}.yaml")
        jobs = {job.path.as_posix(): job for job in recipe.jobs}
        for path in (p for p in files if p.parents[1] == recipe_dir):
            relative = path.relative_to(recipe_dir).as_posix()
            assert relative in jobs, f"{path} is no job of {recipe.path}"
            # options, station fingerprint and --images none all as the recipe asks today
            assert job_state(jobs[relative], recipe_dir, images=False) == "done", path
