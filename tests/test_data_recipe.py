"""Data recipes (``sdp-drake collect --recipe``): parsing, bad input, skip / redo, and that a
recipe job writes the same file as the equivalent ``collect`` flags."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import h5py
import numpy as np
import pytest

from sdp_drake import cli
from sdp_drake.data_recipe import load_recipe
from sdp_drake.demos import data_attrs, num_demos, parts_dir, read_episode, read_progress
from sdp_drake.systems.tasks import task_names

REPO = Path(__file__).resolve().parent.parent
FAKE = "tests.systems.test_collect:fake_episode"


def _recipe(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "recipe.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def _collect(recipe: Path, out: Path, *extra: str) -> int:
    return cli.main(["collect", "--recipe", str(recipe), "--out", str(out), "--no-progress", "--run-episode", FAKE,
                     *extra])


RECIPE = """\
    jobs:
      - group: demos
        tasks: [a, b]
        episodes: 3
        seed: 2
      - group: noise
        tasks: {a: 4}
        seed: 1
        action_noise: 0.02
    """


def test_shipped_recipes_parse_against_the_task_registry() -> None:
    recipes = sorted((REPO / "configs" / "data").glob("*.yaml"))
    assert recipes
    for path in recipes:
        recipe = load_recipe(path, known_tasks=task_names())
        assert recipe.jobs and len({j.path for j in recipe.jobs}) == len(recipe.jobs)


def test_recipe_expands_groups_into_one_file_per_task(tmp_path: Path) -> None:
    recipe = load_recipe(_recipe(tmp_path, RECIPE))
    assert [(str(j.path), j.episodes, j.seed, j.action_noise) for j in recipe.jobs] == [
        ("demos/a.hdf5", 3, 2, 0.0), ("demos/b.hdf5", 3, 2, 0.0), ("noise/a.hdf5", 4, 1, 0.02)]


def test_rerun_skips_finished_files_and_redoes_interrupted_ones(tmp_path: Path, capsys) -> None:
    recipe, out = _recipe(tmp_path, RECIPE), tmp_path / "data"
    assert _collect(recipe, out) == 0
    files = {p.relative_to(out).as_posix(): p for p in out.rglob("*.hdf5")}
    assert sorted(files) == ["demos/a.hdf5", "demos/b.hdf5", "noise/a.hdf5"]
    assert data_attrs(files["noise/a.hdf5"])["env_args"]["collection"]["action_noise"] == 0.02
    first = read_episode(files["demos/a.hdf5"], 0)["actions"]
    mtime = files["demos/b.hdf5"].stat().st_mtime_ns
    # an interrupted file: its parts folder beside it, fewer episodes
    files["demos/a.hdf5"].unlink()
    with h5py.File(files["demos/a.hdf5"], "w") as f:
        f.create_group("data")
    parts_dir(files["demos/a.hdf5"]).mkdir()
    capsys.readouterr()
    assert _collect(recipe, out) == 0
    printed = capsys.readouterr().out
    assert "demos/a.hdf5" in printed and "demos/b.hdf5:" not in printed
    assert files["demos/b.hdf5"].stat().st_mtime_ns == mtime  # not touched
    assert not parts_dir(files["demos/a.hdf5"]).exists()
    assert np.array_equal(read_episode(files["demos/a.hdf5"], 0)["actions"], first)  # the same seeds again
    assert "2 already collected, 1 collected now" in printed


def dying_episode(task: str, seed: int, **kwargs):
    """fake_episode with a third failing; with SDP_TEST_DIE_AFTER=N the process dies abruptly
    (no cleanup, as when a session ends) at the N-th call."""
    import os

    from tests.systems.test_collect import fake_episode

    global _CALLS
    _CALLS += 1
    if _CALLS == int(os.environ.get("SDP_TEST_DIE_AFTER", "0")):
        os._exit(3)
    return fake_episode(task, seed, fail_rate=0.3, **kwargs)


_CALLS = 0


def test_an_interrupted_file_goes_on_where_it_stopped(tmp_path: Path, capsys) -> None:
    import os
    import subprocess
    import sys

    from tests.systems.test_collect import file_arrays

    recipe = _recipe(tmp_path, "jobs:\n  - {group: g, tasks: [a], episodes: 9, seed: 4}\n")
    args = ["collect", "--recipe", str(recipe), "--no-progress", "--run-episode", "tests.test_data_recipe:dying_episode"]
    out, whole = tmp_path / "data", tmp_path / "whole"
    code = f"from sdp_drake import cli; cli.main({[*args, '--out', str(out)]!r})"
    died = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=300,
                          env={**os.environ, "SDP_TEST_DIE_AFTER": "6", "PYTHONPATH": str(REPO)})
    assert died.returncode == 3, died.stderr[-2000:]
    target = out / "g" / "a.hdf5"
    progress = json.loads((parts_dir(target) / "progress.json").read_text())
    assert progress["next_index"] == 5  # the 6th attempt (index 5) never returned
    assert progress["demos"] == num_demos(target)  # the index file names the shards so far
    capsys.readouterr()
    assert cli.main([*args, "--out", str(out), "--status"]) == 0  # collects nothing
    assert "0 of 1 files done, 1 to go on with, 0 to collect; 5 of 9 attempts made (56%)" in capsys.readouterr().out
    assert read_progress(target) == progress
    assert cli.main([*args, "--out", str(out)]) == 0
    resumed = capsys.readouterr().out
    assert cli.main([*args, "--out", str(whole)]) == 0  # the same recipe, never interrupted
    n = num_demos(whole / "g" / "a.hdf5")
    assert f"a: {n}/9 successful" in resumed and f"a: {n}/9 successful" in capsys.readouterr().out
    assert not parts_dir(target).exists()
    assert file_arrays(target) == file_arrays(whole / "g" / "a.hdf5")
    assert 0 < num_demos(target) < 9  # some attempts failed, before and after the interruption
    assert cli.main([*args, "--out", str(out), "--status"]) == 0
    assert "1 of 1 files done, 0 to go on with, 0 to collect; 9 of 9 attempts made" in capsys.readouterr().out
    assert cli.main([*args, "--out", str(tmp_path / "none"), "--status"]) == 0
    assert "0 of 1 files done, 0 to go on with, 1 to collect; 0 of 9" in capsys.readouterr().out
    assert not (tmp_path / "none").exists()


def test_a_finished_file_of_other_options_is_refused(tmp_path: Path, capsys) -> None:
    out = tmp_path / "data"
    assert _collect(_recipe(tmp_path, RECIPE), out) == 0
    changed = _recipe(tmp_path, RECIPE.replace("seed: 2", "seed: 5"))
    capsys.readouterr()
    assert _collect(changed, out) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "demos/a.hdf5 exists but was collected with seed=2" in err


def test_a_finished_file_of_another_station_is_refused(tmp_path: Path, capsys) -> None:
    from sdp_drake.systems.scenario import DEFAULT_SCENARIO

    scenario = tmp_path / "station.yaml"
    scenario.write_text(DEFAULT_SCENARIO.read_text())
    recipe = _recipe(tmp_path, RECIPE.replace("seed: 2", f"seed: 2\n        scenario: {scenario}"))
    out = tmp_path / "data"
    assert _collect(recipe, out) == 0
    capsys.readouterr()
    assert _collect(recipe, out) == 0 and "3 already collected, 0 collected now" in capsys.readouterr().out
    scenario.write_text(DEFAULT_SCENARIO.read_text().replace("fov_y_deg: 62.0", "fov_y_deg: 50.0"))
    assert _collect(recipe, out) == 2  # the static camera's field of view changed under the data
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "demos/a.hdf5 exists but was collected on another station" in err


def test_files_from_before_the_robomimic_env_args_are_still_recognised(tmp_path: Path, capsys) -> None:
    """Files collected when env_args was {"type": "sdp_drake", "env_kwargs": <options>} (data/sdp
    holds such files) are skipped when finished with the recipe's options, refused otherwise."""
    out = tmp_path / "data"
    assert _collect(_recipe(tmp_path, RECIPE), out) == 0
    for path in out.rglob("*.hdf5"):
        with h5py.File(path, "r+") as f:
            env_args = json.loads(f["data"].attrs["env_args"])
            f["data"].attrs["env_args"] = json.dumps({"type": "sdp_drake", "env_name": env_args["env_kwargs"]["task"],
                                                      "env_kwargs": env_args["collection"]})
    capsys.readouterr()
    assert _collect(_recipe(tmp_path, RECIPE), out) == 0
    assert "3 already collected, 0 collected now" in capsys.readouterr().out
    assert _collect(_recipe(tmp_path, RECIPE.replace("action_noise: 0.02", "action_noise: 0.03")), out) == 2
    assert "noise/a.hdf5 exists but was collected with action_noise=0.02" in capsys.readouterr().err


@pytest.mark.parametrize("text, message", [
    ("jobs:\n  - {group: d, tasks: [a], episodes: 2, acton_noise: 0.1}\n", "unknown key 'acton_noise' (did you mean 'action_noise'?)"),
    ("jobs:\n  - {group: d, tasks: [a], episodes: many}\n", "episodes: expected int or null, got 'many'"),
    ("jobs:\n  - {group: d, tasks: [a], episodes: 2, from_skill: move up}\n", "from_skill needs max_seconds"),
    ("jobs:\n  - {group: d, tasks: [a], episodes: 2, from_skill: jump, max_seconds: 1}\n", "unknown skill 'jump'"),
    ("jobs:\n  - {group: d, tasks: [a]}\n", "missing required key 'episodes'"),
    ("jobs:\n  - {group: d, tasks: [a], episodes: 2}\n  - {group: d, tasks: {a: 3}}\n", "writes d/a.hdf5, as job 1"),
    ("jobs:\n  - {group: ../x, tasks: [a], episodes: 2}\n", "group must be a relative folder name"),
    ("jobs:\n  - {group: d, tasks: [a], episodes: 2, block_region: [0.5, 0.4, 0, 1]}\n", "block_region must be"),
    ("jobs:\n  - {group: d, tasks: [a], episodes: 2, after_tasks: 1}\n", "'a' cannot follow a chain"),
    ("jobs:\n  - {group: d, tasks: [push_block], episodes: 2, after_tasks: 1, action_noise: 0.02}\n",
     "after_tasks cannot be combined with action_noise"),
    ("jobz: []\n", "unknown key 'jobz' (did you mean 'jobs'?)"),
    ("jobs: [\n", "not valid YAML"),
])
def test_bad_recipes_are_one_line_and_write_nothing(tmp_path: Path, capsys, text: str, message: str) -> None:
    out = tmp_path / "data"
    assert _collect(_recipe(tmp_path, text), out) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_unknown_task_is_refused_against_the_registry(tmp_path: Path, capsys) -> None:
    recipe = _recipe(tmp_path, "jobs:\n  - {group: d, tasks: [pick_blok], episodes: 2}\n")
    assert cli.main(["collect", "--recipe", str(recipe), "--out", str(tmp_path / "o")]) == 2
    assert "unknown task 'pick_blok'" in capsys.readouterr().err


def test_recipe_refuses_collection_flags(tmp_path: Path, capsys) -> None:
    recipe = _recipe(tmp_path, RECIPE)
    assert _collect(recipe, tmp_path / "o", "--action-noise", "0.1") == 2
    assert "drop --action-noise" in capsys.readouterr().err
    assert cli.main(["collect", "--status", "--out", str(tmp_path / "o")]) == 2
    assert "give --recipe FILE" in capsys.readouterr().err


def test_recipe_job_writes_what_the_collect_flags_write(tmp_path: Path) -> None:
    """The scripted expert through a recipe and through ``collect``'s flags: the same arrays,
    and the recipe's file records where the blocks sit in ``states``."""
    recipe = _recipe(tmp_path, """\
        jobs:
          - {group: g, tasks: {pick_block: 1}, seed: 7, max_seconds: 0.3, block_region: [0.36, 0.56, -0.15, 0.15]}
        """)
    assert cli.main(["collect", "--recipe", str(recipe), "--out", str(tmp_path / "r"), "--no-progress"]) == 0
    assert cli.main(["collect", "--task", "pick_block", "--episodes", "1", "--seed", "7", "--max-seconds", "0.3",
                     "--block-region", "0.36", "0.56", "-0.15", "0.15", "--out", str(tmp_path / "f.hdf5"),
                     "--no-progress"]) == 0
    a, b = read_episode(tmp_path / "r" / "g" / "pick_block.hdf5", 0), read_episode(tmp_path / "f.hdf5", 0)
    for key in ("actions", "states", "skills", "agentview_rgb"):
        assert np.array_equal(a[key], b[key]), key
    blocks = data_attrs(tmp_path / "r" / "g" / "pick_block.hdf5")["block_columns"]
    assert num_demos(tmp_path / "f.hdf5") == 1
    # independent of the layout code: the recorded red block's (x, y) at the start is inside
    # the block region the job asked for
    red = next(b for b in blocks if b["colour"] == "red")
    x, y = a["states"][0, red["xy"]]
    assert 0.36 <= x <= 0.56 and -0.15 <= y <= 0.15
    qw, qx, qy, qz = a["states"][0, red["quaternion"]]
    assert abs(qw * qw + qx * qx + qy * qy + qz * qz - 1) < 1e-6
