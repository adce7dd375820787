"""`--checkpoint NAME`: the shipped names resolve to the installed package's files, paths still work,
an unknown name is one line listing the names."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

import sdp_drake.models
from sdp_drake.checkpoint_names import resolve_checkpoint, shipped_checkpoints
from sdp_drake.cli import main
from sdp_drake.policy.checkpoint import load_policy, read_metadata

SHIPPED = ("sdp_default", "sdp_scratch", "lcdp_scratch", "dp_default")
PACKAGE_CHECKPOINTS = Path(sdp_drake.models.__file__).resolve().parent / "checkpoints"


@pytest.mark.parametrize("name", SHIPPED)
def test_a_shipped_name_resolves_to_the_packaged_file(name: str) -> None:
    path = resolve_checkpoint(name)
    assert path == PACKAGE_CHECKPOINTS / f"{name}.safetensors" and path.is_file()
    assert read_metadata(name) == read_metadata(path)


def test_the_names_are_what_the_package_ships_and_its_data_includes() -> None:
    assert set(SHIPPED) <= set(shipped_checkpoints())
    # a non-editable install carries them: the package data names every .safetensors
    pyproject = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert '"sdp_drake.models" = [' in pyproject and '"**/*.safetensors"' in pyproject


def test_whatever_ships_next_resolves_from_wherever_the_package_is_installed(tmp_path: Path, monkeypatch) -> None:
    installed = tmp_path / "site-packages" / "sdp_drake" / "models"
    (installed / "checkpoints").mkdir(parents=True)
    shutil.copy(PACKAGE_CHECKPOINTS / "dp_default.safetensors", installed / "checkpoints" / "dp_next.safetensors")
    monkeypatch.setattr(sdp_drake.models, "__file__", str(installed / "__init__.py"))
    assert list(shipped_checkpoints()) == ["dp_next"]
    assert resolve_checkpoint("dp_next") == installed / "checkpoints" / "dp_next.safetensors"
    assert load_policy("dp_next").variant == "dp"


def test_an_unknown_name_is_one_line_listing_the_shipped_names() -> None:
    with pytest.raises(FileNotFoundError) as err:
        resolve_checkpoint("sdp_defualt")
    message = str(err.value)
    assert len(message.splitlines()) == 1 and "sdp_defualt" in message
    assert all(name in message for name in SHIPPED)


def test_a_path_still_works_and_an_existing_file_wins_over_a_name(tmp_path: Path, monkeypatch) -> None:
    mine = tmp_path / "mine.safetensors"
    shutil.copy(PACKAGE_CHECKPOINTS / "dp_default.safetensors", mine)
    assert resolve_checkpoint(mine) == mine and resolve_checkpoint(str(mine)) == mine
    monkeypatch.chdir(tmp_path)
    Path("sdp_default").write_bytes(mine.read_bytes())  # a file in the working folder named like a shipped one
    assert resolve_checkpoint("sdp_default") == Path("sdp_default")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        resolve_checkpoint(tmp_path / "missing.safetensors")


def test_eval_and_sim_take_names_and_refuse_unknown_ones(tmp_path: Path, capsys) -> None:
    from sdp_drake.systems.evaluate import _check_checkpoint
    from sdp_drake.systems.policy_loop import resolve_checkpoint as sim_checkpoint

    assert Path(_check_checkpoint("lcdp_scratch")) == PACKAGE_CHECKPOINTS / "lcdp_scratch.safetensors"
    assert sim_checkpoint("dp_default") == PACKAGE_CHECKPOINTS / "dp_default.safetensors"
    for argv in (["eval", "--checkpoint", "no_such_policy", "--tasks", "pick_block", "--episodes", "1",
                  "--no-progress", "--out", str(tmp_path / "e")],
                 ["sim", "--instruction", "open the drawer", "--checkpoint", "no_such_policy",
                  "--out", str(tmp_path / "s")],
                 ["skill-report", "--checkpoint", "no_such_policy", "--out", str(tmp_path / "r")]):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "no_such_policy" in err and all(n in err for n in SHIPPED), err
    assert not any((tmp_path / d).exists() for d in ("e", "s", "r"))

