"""The image cache: memory-mapped frames equal to the in-memory ones, reused, rebuilt when the
file changes, and a training run that does not change with it."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import write_demo_file

from sdp_drake.cli import main
from sdp_drake.policy import data as data_module
from sdp_drake.policy.config import make_config
from sdp_drake.policy.data import load_episodes
from sdp_drake.policy.image_cache import cache_dir

CFG = make_config("tiny", "sdp")  # image_size 32: the 40 x 40 frames are resized


def _frames(episodes) -> list[np.ndarray]:
    return [a for e in episodes for a in (e.static, e.wrist)]


def test_cached_frames_equal_the_resized_ones_and_are_mapped_not_held(tmp_path: Path) -> None:
    files = [write_demo_file(tmp_path / "a.hdf5", n_demos=3, length=7), write_demo_file(tmp_path / "b.hdf5", seed=3)]
    held = load_episodes(files, CFG, image_cache=False)
    mapped = load_episodes(files, CFG, image_cache=True)
    assert [e.source for e in held] == [e.source for e in mapped]
    for a, b in zip(_frames(held), _frames(mapped), strict=True):
        assert a.shape == b.shape == (len(a), 32, 32, 3) and np.array_equal(a, b)
        assert isinstance(b, np.memmap) and not b.flags.writeable and not isinstance(a, np.memmap)
    for e, f in zip(held, mapped):  # everything else is read as before
        assert np.array_equal(e.actions, f.actions) and np.array_equal(e.proprio, f.proprio)
        assert np.array_equal(e.skills, f.skills) and e.instruction == f.instruction and e.finished == f.finished
    assert (cache_dir(files[0]) / "agentview_rgb_32.npy").is_file()


def test_a_cache_is_reused_and_rebuilt_when_its_file_changes(tmp_path: Path, monkeypatch) -> None:
    path = write_demo_file(tmp_path / "a.hdf5")
    first = _frames(load_episodes([path], CFG))

    def no_resizing(*args, **kwargs):
        raise AssertionError("the frames were resized again")

    with monkeypatch.context() as m:  # a second load reads the cache: no image is decoded or resized
        m.setattr(data_module, "resize_image", no_resizing)
        again = _frames(load_episodes([path], CFG))
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))

    path.unlink()  # re-collected: other frames, and another modification time
    write_demo_file(path, seed=9, length=15)
    os.utime(path, ns=(1, 1))
    changed = _frames(load_episodes([path], CFG))
    expected = _frames(load_episodes([path], CFG, image_cache=False))
    assert all(np.array_equal(a, b) for a, b in zip(changed, expected, strict=True))
    assert not any(np.array_equal(a[: len(b)], b[: len(a)]) for a, b in zip(first, changed))
    index = json.loads(next(cache_dir(path).glob("index_*.json")).read_text())
    assert index["source"] == {"size": path.stat().st_size, "mtime_ns": 1}


def test_where_no_cache_can_be_written_the_frames_are_held(tmp_path: Path) -> None:
    path = write_demo_file(tmp_path / "a.hdf5")
    cache_dir(path).write_text("not a folder")  # as unwritable as a read-only data folder is to its reader
    (episode, *_) = load_episodes([path], CFG)
    assert not isinstance(episode.static, np.memmap)
    assert np.array_equal(episode.static, load_episodes([path], CFG, image_cache=False)[0].static)


def test_a_missing_camera_is_named_with_the_cache_too(tmp_path: Path) -> None:
    import h5py

    path = write_demo_file(tmp_path / "a.hdf5")
    with h5py.File(path, "a") as f:
        del f["data/demo_1/obs/eye_in_hand_rgb"]
    with pytest.raises(KeyError, match=r"demo_1/obs has no 'eye_in_hand_rgb'"):
        load_episodes([path], CFG)
    assert not list(cache_dir(path).glob("*.npy"))  # nothing half-built is left to be read


def test_training_on_the_cache_gives_the_run_held_frames_give(tmp_path: Path) -> None:
    path = write_demo_file(tmp_path / "a.hdf5", n_demos=3)
    logs = []
    for name, extra in (("held", ["image_cache=false"]), ("mapped", [])):
        out = tmp_path / name
        assert main(["train", "--data", str(path), "--out", str(out), "preset=tiny", "--no-progress",
                     "policy.optim.batch_size=4", "steps=4", "policy.run.log_every=2", *extra]) == 0
        logs.append([(e["loss"], e["sm"]) for e in json.loads((out / "log.json").read_text())["entries"]])
    assert logs[0] == logs[1] and len(logs[0]) == 2


def test_a_file_being_written_is_read_but_not_cached(tmp_path: Path) -> None:
    from sdp_drake.demos import parts_dir

    path = write_demo_file(tmp_path / "a.hdf5")
    parts_dir(path).mkdir()  # as DemoWriter leaves it while a collection adds episodes
    (episode, *_) = load_episodes([path], CFG)
    assert not isinstance(episode.static, np.memmap) and not cache_dir(path).exists()
