"""State files: episodes without images, packed at consolidation (sdp_drake.state_files)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest

from sdp_drake.demos import DemoWriter, num_demos
from sdp_drake.state_files import (
    PER_TICK,
    RENDER_MANTISSA_BITS,
    StateFileError,
    is_state_file,
    pack_file,
    read_state_demos,
    round_mantissa,
    state_file_lengths,
)
from tests.test_demos import make_episode


def state_episode(seed: int, T: int, forced: bool = False):
    ep = make_episode(seed, T=T, S=9)
    rng = np.random.default_rng(seed + 100)
    forced_skills = np.where(np.arange(T) % 3 == 0, ep.skills, -1) if forced else None
    return replace(ep, agentview_rgb=None, eye_in_hand_rgb=None, render_positions=rng.normal(size=(T, 5)),
                   scene=json.dumps({"seed": seed}), forced_skills=forced_skills)


def write(path: Path, episodes) -> None:
    with DemoWriter(path, "stack_blocks", {"problem_name": "stack_blocks"}, {"type": 2}) as writer:
        for ep in episodes:
            writer.add(ep)


def test_round_mantissa_meets_the_bound_of_its_bits() -> None:
    x = np.random.default_rng(0).normal(size=10_000) * np.logspace(-6, 3, 10_000)
    for bits in (10, 23, RENDER_MANTISSA_BITS):
        y = round_mantissa(x, bits)
        assert np.all(np.abs(y - x) <= np.abs(x) * 2.0 ** -(bits + 1))  # half a unit in the last kept place
        np.testing.assert_array_equal(round_mantissa(y, bits), y)  # rounding twice changes nothing
        assert (y.view(np.uint64) & np.uint64((1 << (52 - bits)) - 1) == 0).all()  # the dropped bits are zero
    np.testing.assert_array_equal(round_mantissa(x, 52), x)
    assert round_mantissa(np.array([1.0 - 2.0 ** -30]), 10)[0] == 1.0  # a carry into the exponent
    with pytest.raises(ValueError):
        round_mantissa(x, 0)


def test_a_collection_of_state_episodes_is_packed_and_reads_back(tmp_path: Path) -> None:
    episodes = [state_episode(0, 4), state_episode(1, 6, forced=True), state_episode(2, 3)]
    path = tmp_path / "states.hdf5"
    write(path, episodes)
    assert is_state_file(path) and num_demos(path) == 3 and state_file_lengths(path) == [4, 6, 3]
    with h5py.File(path) as f:
        assert not [k for k in f["data"] if k.startswith("demo_")]  # one array per field, not a group per episode
    demos = list(read_state_demos(path))
    for ep, demo in zip(episodes, demos):
        np.testing.assert_array_equal(demo.arrays["actions"], ep.actions)
        np.testing.assert_array_equal(demo.arrays["skills"], ep.skills)
        np.testing.assert_array_equal(demo.arrays["render_positions"], round_mantissa(ep.render_positions))
        np.testing.assert_array_equal(demo.arrays["obs/joint_states"], ep.joint_states.astype(np.float32))
        np.testing.assert_array_equal(demo.init_state, ep.init_state)
        assert demo.attrs["language_instruction"] == ep.instruction and demo.attrs["scene"] == ep.scene
        assert ("forced_skills" in demo.arrays) == (ep.forced_skills is not None)
    np.testing.assert_array_equal(demos[1].arrays["forced_skills"], episodes[1].forced_skills)
    before = [d.arrays["render_positions"] for d in demos]
    assert pack_file(path)  # packing a packed file again changes no value
    assert all((a == d.arrays["render_positions"]).all() for a, d in zip(before, read_state_demos(path)))


def test_a_file_of_images_is_not_a_state_file(tmp_path: Path) -> None:
    path = tmp_path / "rgb.hdf5"
    write(path, [make_episode(0, T=3)])
    assert not is_state_file(path) and not pack_file(path)
    with pytest.raises(StateFileError, match="not a state file"):
        list(read_state_demos(path))
    (tmp_path / "broken.hdf5").write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(100))
    with pytest.raises(StateFileError, match="broken.hdf5"):
        list(read_state_demos(tmp_path / "broken.hdf5"))


def test_a_row_major_file_reads_the_same_and_repacks_time_last_smaller(tmp_path: Path) -> None:
    """Layout 1 stored 2-D arrays row by row; layout 2 stores them time last. A file rewritten
    row by row reads back the same values, and packing it again restores layout 2, which holds
    a scene's positions (two joints moving, three objects at rest until one is carried) in fewer bytes."""
    t = np.arange(400)[:, None] * 0.01
    moving = np.sin(t * [1.0, 1.7] + [0.3, 0.9])
    resting = np.where(t < 2.0, [0.4, -0.2, 0.05], [0.4, -0.2, 0.05] + (t - 2.0) * [0.0, 0.1, 0.05])
    episodes = [replace(state_episode(s, 400), render_positions=np.hstack([moving, resting]) + s) for s in range(3)]
    path = tmp_path / "states.hdf5"
    write(path, episodes)
    expected = list(read_state_demos(path))

    def stored_bytes() -> int:
        with h5py.File(path) as f:
            return sum(f["data"][n].id.get_storage_size() for n in ("render_positions", "actions", "init_states"))

    time_last = stored_bytes()
    with h5py.File(path, "r+") as f:
        data = f["data"]
        data.attrs["layout"] = "sdp_drake-states-1"
        for name in [n for n in (*PER_TICK, "init_states") if n in data and data[n].ndim == 2]:
            rows = np.ascontiguousarray(data[name][()].T)
            del data[name]
            data.create_dataset(name, data=rows, chunks=rows.shape, compression="gzip", compression_opts=4, shuffle=True)
    row_major = stored_bytes()
    for _ in range(2):  # as layout 1, then packed again into layout 2
        for want, got in zip(expected, read_state_demos(path), strict=True):
            assert want.arrays.keys() == got.arrays.keys() and want.attrs == got.attrs
            for name, values in want.arrays.items():
                assert got.arrays[name].dtype == values.dtype and np.array_equal(got.arrays[name], values), name
            np.testing.assert_array_equal(got.init_state, want.init_state)
        assert pack_file(path)
    assert stored_bytes() == time_last < 0.95 * row_major, (time_last, row_major)
