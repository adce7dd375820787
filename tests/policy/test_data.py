"""Dataset reading of our HDF5 layout and of LIBERO-style files."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import write_demo_file

from sdp_drake.policy.config import make_config
from sdp_drake.skill_motion import chunks_are_skills
from sdp_drake.skills import SKILLS
from sdp_drake.policy.data import (
    DemoDataset,
    Normalizer,
    augment_images,
    block_yaw_features,
    jitter_proprio,
    load_episodes,
    named_blocks,
    resize_image,
)


def test_reads_both_layouts_and_resizes(demo_file: Path, libero_file: Path) -> None:
    cfg = make_config("tiny", "sdp")
    ds = DemoDataset.from_files([demo_file, libero_file], cfg)
    assert len(ds.episodes) == 4 and len(ds) == 4 * 12
    assert ds.proprio_dim == 8  # 6 joints + 2 fingers
    assert ds.instructions == ["open the drawer", "put the red cube in the bowl"]
    b = ds.batch([0, 12 * 3])
    assert b["static"].shape == (2, 3, 32, 32) and b["static"].dtype == torch.uint8
    assert b["wrist"].shape == (2, 3, 32, 32)
    assert b["skills"].tolist() == [0, -1]  # LIBERO-style file has no skill labels
    assert b["instruction"] == ["put the red cube in the bowl", "open the drawer"]


def test_chunk_padding_repeats_last_action(demo_file: Path) -> None:
    cfg = make_config("tiny", "sdp", chunk_size=5)
    ds = DemoDataset.from_files([demo_file], cfg)
    acts = ds._actions[0]
    chunk = ds.chunk(0, 9)  # steps 9, 10, 11, then padding
    assert np.array_equal(chunk[:3], acts[9:12])
    assert np.array_equal(chunk[3], acts[11]) and np.array_equal(chunk[4], acts[11])
    assert np.array_equal(ds.chunk(0, 0), acts[:5])
    b = ds.batch([11])
    assert torch.equal(b["actions"][0], torch.from_numpy(np.repeat(acts[11:12], 5, 0)))
    w = ds.start_weights(3.0)  # the samples of each episode's first 5 ticks weigh 3
    assert torch.equal(w, torch.where(torch.from_numpy(ds.index[:, 1] < 5), 3.0, 1.0).double())
    assert int((w == 3.0).sum()) == 5 * len(ds.episodes)


def test_episodes_cut_short_give_only_whole_recorded_chunks(tmp_path: Path, demo_file: Path) -> None:
    """A start scene (dones all 0) has no stop after its last action: no padded chunks."""
    cfg = make_config("tiny", "sdp", chunk_size=5)
    starts = write_demo_file(tmp_path / "starts.hdf5", n_demos=3, length=7, finished=False, seed=2)
    ds = DemoDataset.from_files([demo_file, starts], cfg)
    assert [ep.finished for ep in ds.episodes] == [True, True, False, False, False]
    assert len(ds) == 2 * 12 + 3 * (7 - 5 + 1)
    for e in (2, 3, 4):
        ticks = ds.index[ds.index[:, 0] == e, 1]
        assert ticks.tolist() == [0, 1, 2]
        assert np.array_equal(ds.chunk(e, 2), ds._actions[e][2:7])  # the last sample ends on the last action
    assert len(ds.start_indices(1)) == 5
    with pytest.raises(ValueError, match="cut short before one whole chunk"):
        DemoDataset.from_files([write_demo_file(tmp_path / "short.hdf5", length=4, finished=False)], cfg)


@pytest.mark.parametrize("kind", ["minmax", "meanstd"])
def test_normalisation_round_trip(kind: str, demo_file: Path) -> None:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(100, 7)).astype(np.float32) * [1, 2, 3, 4, 5, 6, 0]  # last dim constant
    n = Normalizer.fit(x, kind)
    y = n.normalize(x)
    assert np.allclose(n.unnormalize(y), x, atol=1e-5)
    if kind == "minmax":
        assert np.allclose(y[:, :6].min(0), -1, atol=1e-5) and np.allclose(y[:, :6].max(0), 1, atol=1e-5)
    else:
        assert np.allclose(y[:, :6].mean(0), 0, atol=1e-5) and np.allclose(y[:, :6].std(0), 1, atol=1e-4)
    assert np.allclose(y[:, 6], 0)
    assert Normalizer.from_dict(n.to_dict()).to_dict() == n.to_dict()
    cfg = make_config("tiny", "sdp", normalization=kind)
    ds = DemoDataset.from_files([demo_file], cfg)
    raw = load_episodes([demo_file], cfg)[1].actions
    assert np.allclose(ds.normalizers["actions"].unnormalize(ds._actions[1]), raw, atol=1e-5)


def test_resize_image() -> None:
    img = np.zeros((128, 128, 3), np.uint8)
    img[:64] = 255
    out = resize_image(img, 32)
    assert out.shape == (32, 32, 3) and out.dtype == np.uint8
    assert out[:15].min() == 255 and out[17:].max() == 0
    assert resize_image(np.zeros((20, 30, 3), np.uint8), 40).shape == (40, 40, 3)


def test_augmentations() -> None:
    g = torch.Generator().manual_seed(0)
    img = torch.randint(0, 255, (4, 3, 16, 16), dtype=torch.uint8)
    same = augment_images(img, 0, 0.0, g)
    assert torch.equal(same, img.float())
    shifted = augment_images(img, 2, 0.0, g)
    assert shifted.shape == (4, 3, 16, 16) and not torch.equal(shifted, img.float())
    jittered = augment_images(img, 0, 0.3, g)
    assert jittered.min() >= 0 and jittered.max() <= 255 and not torch.equal(jittered, img.float())


def test_proprio_jitter_has_the_configured_spread() -> None:
    proprio = torch.linspace(-1, 1, 8).repeat(50000, 1)
    assert jitter_proprio(proprio, 0.0, torch.Generator().manual_seed(0)) is proprio
    noisy = jitter_proprio(proprio, 0.05, torch.Generator().manual_seed(0))
    delta = noisy - proprio
    assert abs(float(delta.mean())) < 1e-3
    assert torch.allclose(delta.std(0), torch.full((8,), 0.05), rtol=0.02)  # per dimension
    assert torch.equal(noisy, jitter_proprio(proprio, 0.05, torch.Generator().manual_seed(0)))
    with pytest.raises(ValueError, match="aug_proprio"):
        make_config("tiny", "sdp", aug_proprio=-0.1)


def test_missing_keys_are_reported(tmp_path: Path) -> None:
    f = write_demo_file(tmp_path / "d.hdf5")
    cfg = make_config("tiny", "sdp", proprio_keys=("joint_states", "nope"))
    with pytest.raises(KeyError, match="nope"):
        load_episodes([f], cfg)
    with pytest.raises(FileNotFoundError):
        load_episodes([tmp_path / "missing.hdf5"], cfg)
    ee = make_config("tiny", "sdp", proprio_keys=("ee_states", "gripper_states"))
    assert DemoDataset.from_files([f], ee).proprio_dim == 8


def test_aux_state_columns_are_read_in_order_and_normalised(tmp_path: Path) -> None:
    import h5py

    f = write_demo_file(tmp_path / "d.hdf5")
    rng = np.random.default_rng(3)
    with h5py.File(f, "a") as h:
        for name in ("demo_0", "demo_1"):
            del h["data"][name]["states"]
            h["data"][name]["states"] = rng.uniform(-2, 5, (12, 4)).astype(np.float32)
        states = [np.asarray(h["data"][n]["states"]) for n in ("demo_0", "demo_1")]
    ds = DemoDataset.from_files([f], make_config("tiny", "sdp", aux_state_columns=(3, 1)))
    raw = np.concatenate(states)[:, [3, 1]]
    lo, hi = raw.min(0), raw.max(0)
    b = ds.batch([0, 12 + 5])
    expected = (np.stack([states[0][0, [3, 1]], states[1][5, [3, 1]]]) - (hi + lo) / 2) / ((hi - lo) / 2)
    np.testing.assert_allclose(b["aux"].numpy(), expected, atol=1e-5)
    assert "aux" not in DemoDataset.from_files([f], make_config("tiny", "sdp")).batch([0])
    # statistics given without the targets' (a warm restart from a run without them): fitted here
    given = {k: v for k, v in ds.normalizers.items() if k != "aux"}
    again = DemoDataset(ds.episodes, ds.cfg, given)
    assert again.normalizers["aux"].to_dict() == ds.normalizers["aux"].to_dict()
    with pytest.raises(ValueError, match="4 columns"):
        load_episodes([f], make_config("tiny", "sdp", aux_state_columns=(4,)))
    with h5py.File(f, "a") as h:
        del h["data"]["demo_1"]["states"]
    with pytest.raises(KeyError, match="no 'states'"):
        load_episodes([f], make_config("tiny", "sdp", aux_state_columns=(0,)))
    with pytest.raises(ValueError, match="aux_state_columns"):
        make_config("tiny", "sdp", aux_state_columns=(-1,))


def test_instructed_targets_are_the_named_blocks_in_the_order_named(tmp_path: Path) -> None:
    import h5py

    f = write_demo_file(tmp_path / "d.hdf5", n_demos=3)
    rng = np.random.default_rng(4)
    said = ["stack the blue block on the red block", "push the red block to the left", "open the drawer"]
    with h5py.File(f, "a") as h:
        for i, text in enumerate(said):
            demo = h["data"][f"demo_{i}"]
            del demo["states"]
            demo["states"] = rng.uniform(-1, 3, (12, 5)).astype(np.float32)  # red x, y, blue x, y, other
            demo.attrs["language_instruction"] = text
        states = [np.asarray(h["data"][f"demo_{i}"]["states"]) for i in range(3)]
    cfg = make_config("tiny", "sdp", aux_state_columns=(0, 1, 2, 3), target_blocks=("red", "blue"))
    ds = DemoDataset.from_files([f], cfg)
    # one (x, y) normaliser over both blocks' positions, the same for each slot
    xy = np.concatenate([s[:, :4] for s in states]).reshape(-1, 2)
    lo, hi = xy.min(0), xy.max(0)
    norm = lambda v: (v - (hi + lo) / 2) / ((hi - lo) / 2)  # noqa: E731
    b = ds.batch([4, 12 + 7, 24 + 2])
    np.testing.assert_allclose(b["target"][0].numpy(), np.r_[norm(states[0][4, 2:4]), norm(states[0][4, 0:2])], atol=1e-5)
    np.testing.assert_allclose(b["target"][1].numpy(), np.r_[norm(states[1][7, 0:2]), 0, 0], atol=1e-5)
    np.testing.assert_array_equal(b["target"][2].numpy(), np.zeros(4))
    np.testing.assert_array_equal(b["target_mask"].numpy(), [[1, 1, 1, 1], [1, 1, 0, 0], [0, 0, 0, 0]])
    assert named_blocks("Put the YELLOW block, then the red one, in the bin", ("red", "yellow")) == [1, 0]
    assert named_blocks("pick up the purple block", ("red", "yellow")) == []
    with pytest.raises(ValueError, match="aux_state_columns must be their 4"):
        make_config("tiny", "sdp", aux_state_columns=(0, 1), target_blocks=("red", "blue"))


def test_target_yaw_is_the_named_blocks_yaw_modulo_90_degrees(tmp_path: Path) -> None:
    """With target_yaw_columns each slot is (x, y, cos 4 yaw, sin 4 yaw) of its block, the yaw
    read from quaternions built by scipy from known yaws (any tilt about the block's own z-up
    axis aside), the same for q and -q and for yaws 90 degrees apart."""
    import h5py
    from scipy.spatial.transform import Rotation

    f = write_demo_file(tmp_path / "d.hdf5", n_demos=2)
    rng = np.random.default_rng(5)
    yaws = rng.uniform(-np.pi, np.pi, (2, 12, 2))  # demo, tick, (red, blue)
    with h5py.File(f, "a") as h:
        for i, text in enumerate(["stack the blue block on the red block", "open the drawer"]):
            demo = h["data"][f"demo_{i}"]
            quats = [Rotation.from_euler("z", yaws[i, :, b, None]).as_quat(scalar_first=True) for b in range(2)]
            quats[1][::2] *= -1  # the same rotation
            states = np.concatenate([rng.uniform(-1, 1, (12, 4)), *quats], axis=1)  # red x, y, blue x, y, quaternions
            del demo["states"]
            demo["states"] = states.astype(np.float32)
            demo.attrs["language_instruction"] = text
    cfg = make_config("tiny", "sdp", aux_state_columns=(0, 1, 2, 3), target_blocks=("red", "blue"),
                      target_yaw_columns=tuple(range(4, 12)))
    assert cfg.model.target_slot_dims == 4
    ds = DemoDataset.from_files([f], cfg)
    target = ds.normalizers["target"]
    assert len(target.offset) == 8
    b = ds.batch([5, 12 + 3])
    raw = target.unnormalize(b["target"].numpy()) * b["target_mask"].numpy()
    blue, red = yaws[0, 5, 1], yaws[0, 5, 0]  # named in this order
    np.testing.assert_allclose(raw[0, [2, 3, 6, 7]], [np.cos(4 * blue), np.sin(4 * blue), np.cos(4 * red), np.sin(4 * red)],
                               atol=1e-4)
    np.testing.assert_array_equal(b["target_mask"].numpy(), [np.ones(8), np.zeros(8)])
    turned = np.c_[np.zeros((1, 4)), Rotation.from_euler("z", [[red + np.pi / 2]]).as_quat(scalar_first=True),
                   Rotation.from_euler("z", [[blue - np.pi / 2]]).as_quat(scalar_first=True)]
    np.testing.assert_allclose(block_yaw_features(turned[:, 4:]), ds.episodes[0].yaw4[5:6], atol=1e-5)
    with pytest.raises(ValueError, match="4 quaternion columns"):
        make_config("tiny", "sdp", aux_state_columns=(0, 1, 2, 3), target_blocks=("red", "blue"), target_yaw_columns=(4, 5))


def _excursion_actions(drift_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Still for 5 ticks, a 5 cm "move up" over 10 ticks (``drift_m`` sideways per tick), its
    way back down over 10, still for 10: the shape of systems/excursions.py's excursions."""
    up, down = SKILLS.index("move up"), SKILLS.index("move down")
    z = np.r_[np.zeros(5), 0.005 * np.arange(1, 11), 0.05 - 0.005 * np.arange(1, 11), np.zeros(10)]
    x = np.r_[np.zeros(5), drift_m * np.arange(1, 11), np.full(20, 10 * drift_m)]
    actions = np.zeros((len(z), 7), np.float32)
    actions[:, 0], actions[:, 1], actions[:, 2], actions[:, 6] = 0.4 + x, 0.1, 0.2 + z, 0.07
    forced = np.r_[np.full(5, -1), np.full(10, up), np.full(10, down), np.full(10, -1)].astype(np.int64)
    return actions, forced


def test_an_excursion_chunk_is_its_skill_only_where_it_moves_as_the_skill() -> None:
    actions, forced = _excursion_actions()
    ok = chunks_are_skills(actions, forced, chunk_size=10)
    # a chunk from k ticks into the rise ends k ticks into the way back: it rises 5 - k cm, and
    # "move up" needs 2 cm (k <= 3); from k ticks into the descent it falls 5 - k/2 cm (k <= 6)
    assert np.flatnonzero(ok).tolist() == [5, 6, 7, 8] + [15 + k for k in range(7)]
    # 1.5 mm sideways per tick is 1.5 cm over a chunk: no rise is "move up" any more
    drifting = chunks_are_skills(*_excursion_actions(drift_m=0.0015), chunk_size=10)
    assert not drifting[5:15].any() and drifting[15:25].sum() == 7  # the descent has no drift


@pytest.mark.parametrize("chunks, kept", [("all", 35), ("verified", 15 + 11)])
def test_verified_forced_chunks_leave_out_the_excursion_samples_that_are_not_the_skill(
        tmp_path: Path, chunks: str, kept: int) -> None:
    actions, forced = _excursion_actions()
    cfg = make_config("tiny", "sdp", chunk_size=10, forced_skill_chunks=chunks)
    path = write_demo_file(tmp_path / "excursion.hdf5", n_demos=1, length=len(actions),
                           action_fn=lambda i, n, rng: actions)
    episode = dataclasses.replace(load_episodes([path], cfg)[0], forced=forced)
    ds = DemoDataset([episode], cfg)
    assert len(ds) == kept and ds.left_out == 35 - kept
    assert set(ds.index[:, 1]) >= set(np.flatnonzero(forced < 0))  # every tick outside the excursion stays
    with pytest.raises(ValueError, match="forced_skill_chunks"):
        make_config("tiny", "sdp", forced_skill_chunks="some")
