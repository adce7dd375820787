"""The versioned policy config: old checkpoints load through migrate_config and predict what they
predicted when they were written.

The pinned checkpoint ``tests/artifacts/policy_v1_tiny.safetensors`` and its chunks were written
by the code before the config split (``tests/artifacts/make_policy_v1_tiny.py``), so a change to
the migration, sampling, normalisation or image handling that alters its chunk fails here."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from conftest import PINNED_V1, pinned_v1_config

from sdp_drake.checkpoint_names import shipped_checkpoints
from sdp_drake.policy.checkpoint import CheckpointError, load_policy, read_metadata, save_policy
from sdp_drake.policy.config import _V2_SECTIONS, CONFIG_VERSION, SECTIONS, PolicyConfig, make_config, migrate_config
from sdp_drake.policy.model import SdpModel
from sdp_drake.typed_config import ConfigError

EXPECTED = np.load(PINNED_V1.with_name("policy_v1_tiny_expected.npz"))


def _chunks(model: SdpModel) -> tuple[np.ndarray, list[int], np.ndarray]:
    """The model's chunks, skills and router scores on the pinned inputs, the sampler seeded as when they were written."""
    out = [model.predict_chunk(EXPECTED["static"][i], EXPECTED["wrist"][i], EXPECTED["proprio"][i], str(text),
                               generator=torch.Generator().manual_seed(int(EXPECTED["sampler_seed"])))
           for i, text in enumerate(EXPECTED["instructions"])]
    return np.stack([c for c, _, _ in out]), [s for _, s, _ in out], np.stack([p for _, _, p in out])


def _assert_pinned_chunks(model: SdpModel) -> None:
    chunks, skills, scores = _chunks(model)
    np.testing.assert_allclose(chunks, EXPECTED["chunks"], atol=1e-5)
    np.testing.assert_allclose(scores, EXPECTED["router_scores"], atol=1e-6)
    assert skills == EXPECTED["skills"].tolist()


def test_the_pinned_v1_checkpoint_predicts_what_it_predicted_when_written() -> None:
    assert "config_version" not in pinned_v1_config()  # written in the flat layout, version 1
    model = load_policy(PINNED_V1)
    assert model.cameras == ("static", "wrist") and model.cfg.model.keypoints == 2
    _assert_pinned_chunks(model)


def test_a_checkpoint_saved_now_stores_the_current_version_and_predicts_the_same(tmp_path: Path) -> None:
    path = save_policy(load_policy(PINNED_V1), tmp_path / "resaved.safetensors", step=3)
    stored = json.loads(read_metadata(path)["config"])
    assert stored["config_version"] == CONFIG_VERSION == 6 and set(stored) == {"config_version", "variant", "preset",
                                                                              *SECTIONS}
    assert stored["model"]["cameras"] == ["static", "wrist"]
    again = load_policy(path)
    assert again.cfg == load_policy(PINNED_V1).cfg
    _assert_pinned_chunks(again)


def test_the_flat_v1_config_migrates_to_the_split_one() -> None:
    # what the generator script built, split: every value lands in its section unchanged
    assert PolicyConfig.from_dict(pinned_v1_config()) == make_config("tiny", "sdp", keypoints=2)
    # fields added during version 1 default to the behaviour before them; the sampler to the training range
    oldest = {k: v for k, v in pinned_v1_config().items() if k not in (
        "orth_form", "aug_proprio", "keypoints", "start_weight", "aux_state_columns", "aux_weight", "aux_condition",
        "target_blocks", "target_yaw_columns", "ema_warmup", "val_fraction", "sampling_sigma_min",
        "sampling_sigma_max", "camera_keys")}
    assert PolicyConfig.from_dict(oldest) == make_config(
        "tiny", "sdp", orth_form="cos", keypoints=0, ema_warmup=False, sampling_sigma_min=0.001, sampling_sigma_max=80.0)
    v2 = migrate_config(pinned_v1_config())
    assert v2["config_version"] == 6 and v2["model"]["cameras"] == ("static", "wrist")
    assert migrate_config(v2) == v2  # the current version passes through


def test_version_6_layout_is_version_2s_with_the_four_fields_added_since() -> None:
    # while CONFIG_VERSION is 6 the frozen version 2 layout plus the four fields added since are the dataclasses
    assert CONFIG_VERSION == 6
    model = list(_V2_SECTIONS["model"])
    model.insert(model.index("sampling_sigma_max") + 1, "skill_guidance")
    v6 = {**_V2_SECTIONS, "model": tuple(model),
          "data": (*_V2_SECTIONS["data"], "train_fraction", "forced_skill_chunks"),
          "optim": (*_V2_SECTIONS["optim"], "autocast")}
    assert {s: tuple(f.name for f in dataclasses.fields(cls)) for s, cls in SECTIONS.items()} == v6
    # a version 2 config trained on every episode, versions 2 and 3 in float32, up to 4 sampled forced
    # skills unguided, and up to 5 trained on every sample of an excursion
    v2 = migrate_config(pinned_v1_config())
    assert v2["data"]["train_fraction"] == 1.0 and v2["optim"]["autocast"] == "none"
    assert v2["model"]["skill_guidance"] == 1.0 and v2["data"]["forced_skill_chunks"] == "all"
    assert PolicyConfig.from_dict({**v2, "config_version": 5, "data": {
        k: v for k, v in v2["data"].items() if k != "forced_skill_chunks"}}).data.forced_skill_chunks == "all"
    assert PolicyConfig.from_dict({**v2, "config_version": 4, "model": {
        k: v for k, v in v2["model"].items() if k != "skill_guidance"}}).model.skill_guidance == 1.0
    assert PolicyConfig.from_dict({**v2, "config_version": 2, "data": {
        k: v for k, v in v2["data"].items() if k != "train_fraction"}}).data.train_fraction == 1.0
    assert PolicyConfig.from_dict({**v2, "config_version": 3, "optim": {
        k: v for k, v in v2["optim"].items() if k != "autocast"}}).optim.autocast == "none"


@pytest.mark.parametrize("name", sorted(shipped_checkpoints()))
def test_every_shipped_checkpoint_config_migrates(name: str) -> None:
    stored = json.loads(read_metadata(name)["config"])
    assert stored["camera_keys"] == ["agentview_rgb", "eye_in_hand_rgb"]  # all written in version 1
    assert PolicyConfig.from_dict(stored).model.cameras == ("static", "wrist")


@pytest.mark.parametrize("change, message", [
    ({"config_version": 7}, "config_version 7; this code reads versions 1 to 6"),
    ({"config_version": True}, "config_version True"),
    ({"lr_sched": "cosine"}, "(version 1): unknown fields ['lr_sched']"),
    ({"camera_keys": ["agentview_rgb", "frontview_rgb"]}, "are not the LIBERO cameras"),
    ({"extra": {"note": 1}}, "non-empty 'extra'"),
    ({"lr_schedule": "linear"}, "policy config: lr_schedule must be 'cosine' or 'constant'"),
    ({"keypoints": "8"}, "policy config: model: keypoints: expected int, got '8'"),
])
def test_a_bad_v1_config_is_one_clear_error(change: dict, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        PolicyConfig.from_dict({**pinned_v1_config(), **change})
    assert message in str(err.value) and len(str(err.value).splitlines()) == 1, err.value


@pytest.mark.parametrize("change, message", [
    (lambda d: d["model"].update(keypoint=2), "model: unknown key 'keypoint' (did you mean 'keypoints'?)"),
    (lambda d: d.update(optimiser={}), "policy config: unknown key 'optimiser'"),
    (lambda d: d["run"].update(steps=1.5), "run: steps: expected int"),
])
def test_a_bad_v2_config_is_one_clear_error(change, message: str) -> None:
    stored = make_config("tiny", "sdp").to_dict()
    change(stored)
    with pytest.raises(ConfigError) as err:
        PolicyConfig.from_dict(stored)
    assert message in str(err.value), err.value


def test_a_checkpoint_from_a_newer_version_is_refused_naming_the_file(tmp_path: Path) -> None:
    from safetensors.torch import load_file, save_file

    meta = read_metadata(PINNED_V1)
    newer = json.dumps({**make_config("tiny", "sdp", keypoints=2).to_dict(), "config_version": 9})
    path = tmp_path / "newer.safetensors"
    save_file(load_file(str(PINNED_V1)), str(path), metadata={**meta, "config": newer})
    with pytest.raises(CheckpointError, match=r"newer\.safetensors: policy config has config_version 9"):
        load_policy(path)
