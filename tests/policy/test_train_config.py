"""Training configs (``sdp-drake train --config``): the same run as the flags, block columns
from the data's metadata, the run record, resume, and bad input."""

from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import h5py
import pytest
import torch
import yaml
from conftest import write_demo_file
from safetensors.torch import load_file

from sdp_drake.cli import main
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.train_config import load_train_config

REPO = Path(__file__).resolve().parents[2]
BLOCKS = [{"body": "red_block", "colour": "red", "xy": [0, 1], "quaternion": [0, 1, 2, 0]},
          {"body": "blue_block", "colour": "blue", "xy": [2, 1], "quaternion": [2, 1, 0, 0]}]


def _with_blocks(path: Path, blocks: list[dict] = BLOCKS) -> Path:
    with h5py.File(path, "a") as f:
        f["data"].attrs["block_columns"] = json.dumps(blocks)
    return path


def _config(tmp_path: Path, data: Path, policy: str = "") -> Path:
    path = tmp_path / "train.yaml"
    path.write_text(textwrap.dedent(f"""\
        data:
          files: [{data}]
        preset: tiny
        steps: 3
        seed: 2
        fp16_export: false
        policy:
          optim: {{batch_size: 4}}
          run: {{log_every: 1}}
        {policy}
        """))
    return path


def _train(config: Path, out: Path, *extra: str) -> int:
    return main(["train", "--config", str(config), "--out", str(out), "--no-progress", *extra])


def test_config_trains_what_the_equivalent_flags_train(demo_file: Path, tmp_path: Path) -> None:
    config = _config(tmp_path, demo_file, policy="  model: {keypoints: 2}")
    assert _train(config, tmp_path / "a") == 0
    assert main(["train", "--data", str(demo_file), "--out", str(tmp_path / "b"), "preset=tiny", "steps=3",
                 "seed=2", "policy.optim.batch_size=4", "policy.model.keypoints=2", "policy.run.log_every=1",
                 "--no-progress"]) == 0
    a, b = load_file(tmp_path / "a" / "policy.safetensors"), load_file(tmp_path / "b" / "policy.safetensors")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    record = yaml.safe_load((tmp_path / "a" / "config.yaml").read_text())
    assert record["config_file"] == str(config) and record["overrides"] == []
    assert record["data_files"] == [str(demo_file)] and record["resolved"]["policy"]["model"]["keypoints"] == 2


def test_overrides_change_the_run_and_are_recorded(demo_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert _train(_config(tmp_path, demo_file), out, "steps=2", "variant=lcdp", "policy.optim.lr=0.001") == 0
    log = json.loads((out / "log.json").read_text())
    assert log["config"]["variant"] == "lcdp" and log["config"]["optim"]["lr"] == 0.001
    assert [e["step"] for e in log["entries"]] == [1, 2]
    record = yaml.safe_load((out / "config.yaml").read_text())
    assert record["overrides"] == ["steps=2", "variant=lcdp", "policy.optim.lr=0.001"]


def test_overrides_may_sit_on_both_sides_of_options(demo_file: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    config = str(_config(tmp_path, demo_file))
    assert main(["train", "--config", config, "steps=2", "--out", str(out), "--no-progress", "variant=lcdp"]) == 0
    assert yaml.safe_load((out / "config.yaml").read_text())["overrides"] == ["steps=2", "variant=lcdp"]
    with pytest.raises(SystemExit) as exc:  # a stray word is still refused, naming it
        main(["train", "--config", config, "steps=2", "--out", str(tmp_path / "b"), "--no-progress", "lcdp"])
    assert exc.value.code == 2 and "unrecognized arguments: lcdp" in capsys.readouterr().err


def test_block_columns_come_from_the_data_files(demo_file: Path, tmp_path: Path) -> None:
    out = tmp_path / "run"
    config = _config(tmp_path, _with_blocks(demo_file))
    config.write_text(config.read_text().replace("data:\n", "data:\n  aux_blocks: true\n  instructed_target: true\n"
                                                 "  target_yaw: true\n", 1))
    assert _train(config, out) == 0
    cfg = load_policy(out / "policy.safetensors").cfg.model
    assert cfg.aux_state_columns == (0, 1, 2, 1)
    assert cfg.target_blocks == ("red", "blue")
    assert cfg.target_yaw_columns == (0, 1, 2, 0, 2, 1, 0, 0)


def test_block_columns_must_be_recorded_and_agree(demo_file: Path, tmp_path: Path, capsys) -> None:
    other = write_demo_file(tmp_path / "other.hdf5", seed=3)
    config = tmp_path / "c.yaml"
    config.write_text(f"data: {{files: [{demo_file}, {other}], aux_blocks: true}}\npreset: tiny\n")
    assert _train(config, tmp_path / "r1") == 2
    assert "records no block_columns" in capsys.readouterr().err
    _with_blocks(demo_file)
    _with_blocks(other, BLOCKS[::-1])
    assert _train(config, tmp_path / "r2") == 2
    assert "places the blocks in other state columns" in capsys.readouterr().err
    assert not (tmp_path / "r1").exists() and not (tmp_path / "r2").exists()


def test_resume_continues_and_refuses_a_changed_config(demo_file: Path, tmp_path: Path, capsys) -> None:
    config, out = _config(tmp_path, demo_file), tmp_path / "run"
    assert _train(config, out, "steps=2") == 0
    assert _train(config, out, "steps=3", "--resume") == 2
    assert "--resume: steps differs from the run's config" in capsys.readouterr().err
    assert _train(config, out, "steps=2") == 2
    assert "already holds a training run" in capsys.readouterr().err
    assert _train(config, out, "steps=2", "--resume") == 0
    config.write_text("description: the same run, described\n" + config.read_text())
    assert _train(config, out, "steps=2", "--resume") == 0  # prose is not part of the run
    config.write_text(config.read_text().replace("seed: 2", "seed: 5"))
    assert _train(config, out, "steps=2", "--resume") == 2


def test_a_run_stopped_before_its_first_checkpoint_starts_again(demo_file: Path, tmp_path: Path, capsys) -> None:
    config, out = _config(tmp_path, demo_file), tmp_path / "run"
    assert _train(config, out, "steps=2") == 0
    finished = load_file(str(out / "policy.safetensors"))
    for name in ("train_state.pt", "policy.safetensors"):  # as a kill before step checkpoint_every leaves it
        (out / name).unlink()
    assert _train(config, out, "steps=3") == 2  # another config on top of it is refused
    assert "steps differs from the run's config" in capsys.readouterr().err
    for extra in ((), ("--resume",)):  # with or without --resume, the same run from its start
        assert _train(config, out, "steps=2", *extra) == 0
        again = load_file(str(out / "policy.safetensors"))
        assert all(torch.equal(finished[k], again[k]) for k in finished)
        for name in ("train_state.pt", "policy.safetensors"):
            (out / name).unlink()


@pytest.mark.parametrize("text, message", [
    ("data: {files: [DATA]}\nstep: 3\n", "unknown key 'step' (did you mean 'steps'?)"),
    ("data: {files: [DATA]}\nsteps: many\n", "steps: expected int or null, got 'many'"),
    ("data: {files: [DATA]}\npolicy: {model: {keypoint: 2}}\n",
     "policy.model: unknown key 'keypoint' (did you mean 'keypoints'?)"),
    ("data: {files: [DATA]}\npolicy: {optim: {lr: fast}}\n", "policy.optim.lr: expected float, got 'fast'"),
    ("data: {files: [DATA]}\npolicy: {model: {aux_state_columns: [1]}}\n", "policy.model.aux_state_columns is set by"),
    ("data: {files: [DATA]}\npolicy: {lr: 0.001}\n", "policy.lr is now policy.optim.lr"),  # the layout before the split
    ("data: {files: [DATA]}\npolicy: {optim: 3}\n", "policy.optim: expected a mapping of its fields"),
    ("data: {files: [DATA]}\nvariant: sdpp\n", "unknown variant 'sdpp'"),
    ("data: {files: [DATA], instructed_target: true}\n", "set both"),
    ("data: {files: [nowhere.hdf5]}\n", "data file nowhere.hdf5 does not exist"),
    ("data: {files: [NOTHDF5]}\n", "is not an HDF5 file"),
    ("data: {files: [PARTIAL]}\n", "is not finished (partial.hdf5.parts beside it)"),
    ("data: {recipe: RECIPE}\n", "is missing: run sdp-drake collect --recipe"),
    ("variant: sdp\n", "missing required key 'data'"),
])
def test_bad_configs_are_one_line_and_write_nothing(demo_file: Path, tmp_path: Path, capsys, text: str,
                                                    message: str) -> None:
    recipe = tmp_path / "r.yaml"
    recipe.write_text("jobs:\n  - {group: g, tasks: [pick_block], episodes: 1}\n")
    (tmp_path / "not.hdf5").write_text("text")
    shutil.copy(demo_file, tmp_path / "partial.hdf5")
    (tmp_path / "partial.hdf5.parts").mkdir()  # as a collection in progress leaves it
    config = tmp_path / "c.yaml"
    config.write_text(text.replace("DATA", str(demo_file)).replace("RECIPE", str(recipe))
                      .replace("NOTHDF5", str(tmp_path / "not.hdf5")).replace("PARTIAL", str(tmp_path / "partial.hdf5")))
    out = tmp_path / "run"
    assert _train(config, out) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and message in err, err
    assert not out.exists()


def test_config_refuses_the_flags_it_sets(demo_file: Path, tmp_path: Path, capsys) -> None:
    assert _train(_config(tmp_path, demo_file), tmp_path / "r", "--variant", "lcdp") == 2
    assert "--config sets --variant itself" in capsys.readouterr().err


def test_shipped_configs_differ_from_sdp_only_where_they_say() -> None:
    """lcdp and dp are the sdp config with the variant changed: same data, budget and fields."""
    sdp, sdp_raw = load_train_config(REPO / "configs" / "train" / "sdp.yaml")
    assert sdp.variant == "sdp" and sdp.recipes == [f"configs/data/{r}.yaml" for r in ("sdp", "random", "excursions", "chains")]
    for name in ("lcdp", "dp"):
        cfg, raw = load_train_config(REPO / "configs" / "train" / f"{name}.yaml")
        assert cfg.variant == name
        differ = {k for k in set(raw) | set(sdp_raw) if raw.get(k) != sdp_raw.get(k)}
        assert differ == {"variant", "description"}
    # sdp_scratch's run: the same config on the plain demonstrations alone, for 15,000 steps
    scratch, raw = load_train_config(REPO / "configs" / "train" / "sdp_scratch.yaml")
    assert scratch.recipes == ["configs/data/sdp.yaml"] and scratch.steps == 15000
    assert {k for k in set(raw) | set(sdp_raw) if raw.get(k) != sdp_raw.get(k)} == {"data", "steps", "description"}
    assert {k for k in raw["data"] if raw["data"][k] != sdp_raw["data"][k]} == {"recipe"}


def test_several_recipes_feed_their_files_in_order(tmp_path: Path, demo_file: Path, capsys) -> None:
    import shutil

    for name in ("one", "two"):
        (tmp_path / f"{name}.yaml").write_text(f"jobs:\n  - {{group: g, tasks: [t{name}], episodes: 1}}\n")
        folder = tmp_path / "data" / name / "g"
        folder.mkdir(parents=True)
        shutil.copy(demo_file, folder / f"t{name}.hdf5")
    config = tmp_path / "c.yaml"
    config.write_text(f"data: {{recipe: [{tmp_path / 'one.yaml'}, {tmp_path / 'two.yaml'}]}}\npreset: tiny\n")
    import os

    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        cfg, _ = load_train_config(config)
        assert [p.as_posix() for p in cfg.data_files()] == ["data/one/g/tone.hdf5", "data/two/g/ttwo.hdf5"]
        config.write_text(config.read_text().replace("]}", "], dir: elsewhere}"))
        assert main(["train", "--config", str(config), "--out", "run"]) == 2
        assert "data.dir is the folder of one recipe" in capsys.readouterr().err
    finally:
        os.chdir(cwd)


def test_shipped_training_configs_parse_and_name_shipped_recipes() -> None:
    for path in sorted((REPO / "configs" / "train").glob("*.yaml")):
        cfg, _ = load_train_config(path)
        assert cfg.recipes and all((REPO / r).is_file() for r in cfg.recipes), path


ABLATION = REPO / "configs" / "train" / "ablation"
ROWS = {  # row -> what it changes relative to the ablation base (the paper's Table 3 and our variants)
    "dp": {"variant": "dp"}, "lcdp": {"variant": "lcdp"}, "prior": {"variant": "prior"},
    "skill": {"variant": "skill"}, "sdp": {"variant": "sdp"},
    "sdp_add": {"policy.model.skill_cond": "add"}, "sdp_concat": {"policy.model.skill_cond": "concat"},
    "sdp_film": {"policy.model.skill_cond": "film"},
    "sdp_paper": {"data.aux_blocks": False, "data.instructed_target": False, "policy.optim.skill_label_weight": 0,
                  "policy.optim.orth_form": "cos", "policy.model.aux_condition": False,
                  "policy.optim.router_balance_weight": 0},
    "sdp_paper_balance": {"data.aux_blocks": False, "data.instructed_target": False,
                          "policy.optim.skill_label_weight": 0, "policy.optim.orth_form": "cos",
                          "policy.model.aux_condition": False, "policy.optim.router_balance_weight": 0.01},
}


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        out.update(_flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
    return out


def test_ablation_rows_differ_from_their_base_only_in_what_they_name() -> None:
    assert {p.stem for p in ABLATION.glob("*.yaml")} == set(ROWS) | {"base"}
    _, base = load_train_config(ABLATION / "base.yaml")
    flat_base = _flat(base)
    for row, change in ROWS.items():
        _, raw = load_train_config(ABLATION / f"{row}.yaml")
        flat = _flat(raw)
        differ = {k for k in set(flat) | set(flat_base) if flat.get(k) != flat_base.get(k)} - {"description"}
        assert differ <= set(change) and all(flat[k] == v for k, v in change.items()), row
        assert flat["steps"] == flat_base["steps"] and flat["data.recipe"] == flat_base["data.recipe"]  # one budget


@pytest.mark.parametrize("row", ["dp", "lcdp", "sdp"])
def test_the_baseline_rows_are_the_recipe_runs(row: str) -> None:
    """The ablation table's dp, lcdp and sdp rows reuse the runs of configs/train/ROW.yaml."""
    _, recipe = load_train_config(REPO / "configs" / "train" / f"{row}.yaml")
    _, ablation = load_train_config(ABLATION / f"{row}.yaml")
    recipe, ablation = _flat(recipe), _flat(ablation)
    recipe.pop("description"), ablation.pop("description")
    assert ablation == recipe


@pytest.mark.parametrize("row", sorted(ROWS))
def test_every_ablation_row_trains(row: str, demo_file: Path, tmp_path: Path) -> None:
    _with_blocks(demo_file)
    out = tmp_path / row
    assert main(["train", "--config", str(ABLATION / f"{row}.yaml"), "--out", str(out), "--no-progress",
                 "preset=tiny", "steps=1", "data.recipe=null", f"data.files=[{demo_file}]",
                 "policy.optim.batch_size=4", "fp16_export=false", "threads=1"]) == 0
    assert load_policy(out / "policy.safetensors").cfg.variant == (ROWS[row].get("variant") or "sdp")


@pytest.mark.parametrize("text, want", [("1e-4", 1e-4), ("3E+2", 300.0), ("-2.5e-3", -2.5e-3)])
def test_floats_in_exponent_notation_are_numbers(text: str, want: float) -> None:
    """YAML 1.1 (PyYAML) reads 1e-4 as text; a float field takes it as the number it spells."""
    from sdp_drake.typed_config import ConfigError, coerce, parse_override

    _, value = parse_override(f"policy.optim.lr={text}")
    assert coerce(value, float, "lr") == want
    with pytest.raises(ConfigError):
        coerce("fast", float, "lr")
    with pytest.raises(ConfigError):
        coerce("nan", float, "lr")  # text that float() reads, but no number written out
