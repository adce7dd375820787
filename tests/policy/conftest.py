"""Shared helpers for the policy tests: tiny synthetic HDF5 files in the LIBERO layout."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

PINNED_V1 = Path(__file__).resolve().parents[1] / "artifacts" / "policy_v1_tiny.safetensors"


def pinned_v1_config() -> dict:
    """The flat config (version 1) the pinned checkpoint stores: a dict written by the code before the split."""
    from sdp_drake.policy.checkpoint import read_metadata

    return json.loads(read_metadata(PINNED_V1)["config"])


# The models in these tests are tiny: one thread avoids OpenMP synchronisation costs, which
# grow by 10x and more when the 2 cores are shared with other processes.
torch.set_num_threads(1)


def write_demo_file(
    path: Path,
    *,
    n_demos: int = 2,
    length: int = 12,
    size: int = 40,
    with_skills: bool = True,
    instruction: str = "put the red cube in the bowl",
    seed: int = 0,
    action_fn=None,
    finished: bool = True,
) -> Path:
    """A LIBERO-style file; ``with_skills`` adds our per-step ground-truth skill ids;
    ``finished=False`` writes episodes cut short (``dones`` all 0, as ``--max-seconds`` does)."""
    import h5py

    rng = np.random.default_rng(seed)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_name"] = "synthetic"
        data.attrs["problem_info"] = json.dumps({"language_instruction": instruction, "problem_name": "x"})
        data.attrs["env_args"] = json.dumps({})
        data.attrs["num_demos"] = n_demos
        data.attrs["total"] = n_demos * length
        for i in range(n_demos):
            d = data.create_group(f"demo_{i}")
            t = np.arange(length, dtype=np.float32)
            actions = (
                action_fn(i, length, rng) if action_fn is not None
                else np.stack([t * 0.01 * (i + 1)] * 7, axis=1).astype(np.float32) + np.arange(7, dtype=np.float32)
            )
            d.create_dataset("actions", data=actions)
            d.create_dataset("states", data=np.zeros((length, 3), np.float32))
            d.create_dataset("robot_states", data=np.zeros((length, 3), np.float32))
            d.create_dataset("rewards", data=np.zeros(length, np.float32))
            dones = np.zeros(length, np.uint8)
            dones[-1] = finished  # LIBERO ends a finished episode with done = 1
            d.create_dataset("dones", data=dones)
            obs = d.create_group("obs")
            obs.create_dataset("agentview_rgb", data=rng.integers(0, 255, (length, size, size, 3), dtype=np.uint8))
            obs.create_dataset("eye_in_hand_rgb", data=rng.integers(0, 255, (length, size, size, 3), dtype=np.uint8))
            obs.create_dataset("joint_states", data=rng.normal(size=(length, 6)).astype(np.float32))
            obs.create_dataset("gripper_states", data=rng.uniform(0, 0.04, (length, 2)).astype(np.float32))
            obs.create_dataset("ee_states", data=rng.normal(size=(length, 6)).astype(np.float32))
            if with_skills:
                d.create_dataset("skills", data=(np.arange(length) % 8).astype(np.int64))
            d.attrs["num_samples"] = length
            d.attrs["init_state"] = np.zeros(3)
    return path


@pytest.fixture
def demo_file(tmp_path: Path) -> Path:
    return write_demo_file(tmp_path / "demos.hdf5")


@pytest.fixture
def libero_file(tmp_path: Path) -> Path:
    return write_demo_file(tmp_path / "libero.hdf5", with_skills=False, size=48, instruction="open the drawer", seed=1)
