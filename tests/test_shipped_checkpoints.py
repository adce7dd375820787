"""The shipped checkpoints on the main job's scene: ``sdp-drake sim --instruction "put the red
block in the bin"`` at seed 0, its first two chunks run in the closed loop as sim runs them
(cameras on, one torch thread, the sampler seeded by the seed).

Each chunk is checked against what does not come from the policy: the arm's TCP, the red
block's pose in the task instance, the expert's skill labels on the same scene, and the sampler
range each checkpoint was evaluated with. So a change to sampling, normalisation or image
handling that turns a policy's first move away from the block fails the suite.

``dp_default`` is the weak baseline (7 of the protocol's 189 episodes): on this scene it
heads away from the red block, so for it only what holds of any sound policy is asserted
(finite actions inside its action normaliser's range, each chunk starting at the arm)."""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch

from sdp_drake.models import MODELS_DIR
from sdp_drake.policy.model import SdpModel
from sdp_drake.skills import SKILLS
from sdp_drake.systems.policy_loop import PolicySpec, expert_labels
from sdp_drake.systems.rollout import build_closed_loop, run_episode
from sdp_drake.systems.scenario import load_scenario
from sdp_drake.systems.scene import main_job_instance
from sdp_drake.systems.sdp_policy import sdp_policy_factory
from sdp_drake.systems.tasks import WorldView

REPO = Path(__file__).resolve().parents[1]
STORED_MAIN_JOB = REPO / "results" / "current" / "sdp_default" / "main_job" / "seed_0" / "summary.json"
FIRST_CHUNK = REPO / "tests" / "artifacts" / "sdp_default_first_chunk.npz"  # make_sdp_default_first_chunk.py
INSTRUCTION = "put the red block in the bin"
SEED = 0
CHUNKS = 2
# checkpoint -> (sampler sigma_min, sigma_max) it was evaluated with, and whether it heads for the block
SHIPPED = {
    "sdp_default": ((0.001, 80.0), True),
    "sdp_scratch": ((0.05, 2.5), True),
    "lcdp_scratch": ((0.001, 80.0), True),
    "dp_default": ((0.001, 80.0), False),
}
FP16 = 1e-3  # the float16 rounding of a normaliser's offset and scale near 1.57 (yaw), 1e-3 m or rad
START_GAP = 0.04  # m: a chunk's first target lies this close to the TCP (measured at most 27 mm)


@dataclass(frozen=True)
class Rollout:
    model: SdpModel
    actions: np.ndarray  # (ticks, 7) the commanded TCP position, rotation vector and gripper opening
    tcp: np.ndarray  # (ticks, 3) the TCP's position when each action was commanded
    skills: np.ndarray  # (ticks,) the policy's skill, -1 without a router
    period: float  # s between ticks


@functools.cache
def main_job():
    instance, matched = main_job_instance(INSTRUCTION, SEED)
    assert matched is not None and instance.roles == {"block": "red_block"}
    return instance


@functools.cache
def first_chunks(name: str) -> Rollout:
    """The first CHUNKS chunks of checkpoint ``name`` in the main job's episode, as sim runs it."""
    torch.set_num_threads(1)
    loop = build_closed_loop(load_scenario(), policy_factory=sdp_policy_factory(
        MODELS_DIR / "checkpoints" / f"{name}.safetensors", seed=SEED, threads=1))
    period, k = loop.station.scenario.policy_period, loop.policy.model.chunk_size
    result = run_episode(loop, main_job(), time_limit=CHUNKS * k * period)
    plant = loop.station.plant
    context = plant.CreateDefaultContext()
    tcp = []
    for row in result.rows:
        plant.SetPositionsAndVelocities(context, row["plant_state"])
        tcp.append(WorldView(plant, context).tcp_pose().translation())
    return Rollout(loop.policy.model, result.series("action"), np.array(tcp), result.skills, period)


@functools.cache
def expert_skills(ticks: int, period: float) -> np.ndarray:
    """The scripted expert's skill labels on the main job's scene for its first ``ticks`` ticks."""
    return expert_labels(PolicySpec("expert", time_limit=ticks * period), main_job(), ticks)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_the_sampler_range_is_the_one_the_checkpoint_was_evaluated_with(name):
    cfg = first_chunks(name).model.cfg
    assert (cfg.model.sampling_sigma_min, cfg.model.sampling_sigma_max) == SHIPPED[name][0]


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_chunks_are_finite_in_range_and_start_at_the_arm(name):
    run = first_chunks(name)
    model, actions, tcp, k = run.model, run.actions, run.tcp, run.model.chunk_size
    assert actions.shape == (CHUNKS * k, 7) and np.isfinite(actions).all()
    actions_norm = model.normalizers["actions"]
    # (to within the float16 rounding of the stored offset and scale: 1e-3 m or rad)
    assert (actions >= actions_norm.low - FP16).all() and (actions <= actions_norm.high + FP16).all()
    for c in range(CHUNKS):  # where the arm is when the chunk begins, not where the data's mean is
        gap = np.linalg.norm(actions[c * k, :3] - tcp[c * k])
        assert gap < START_GAP, (name, c, gap)


@pytest.mark.parametrize("name", sorted(n for n, (_, heads) in SHIPPED.items() if heads))
def test_chunks_head_for_the_named_block(name):
    run = first_chunks(name)
    model, actions, tcp, skills, k = run.model, run.actions, run.tcp, run.skills, run.model.chunk_size
    instance = main_job()
    blocks = {n: pose.translation()[:2] for n, pose in instance.block_poses.items()}
    red = blocks["red_block"]
    to_red = np.linalg.norm(actions[:, :2] - red, axis=1)
    # every step of both chunks closer to the red block (xy), from 22 cm to within 7 cm (measured 3-5)
    assert (np.diff(to_red) < 0).all(), (name, to_red.round(3))
    assert to_red[0] > 0.18 and to_red[-1] < 0.07, (name, to_red.round(3))
    # and it is the red block the arm approaches: it gained 18-20 cm, no other block more than 7
    gained = {n: np.linalg.norm(tcp[0, :2] - p) - np.linalg.norm(actions[-1, :2] - p) for n, p in blocks.items()}
    assert max(gained, key=gained.get) == "red_block" and all(
        gained["red_block"] > g + 0.08 for n, g in gained.items() if n != "red_block"), (name, gained)
    # the gripper stays open on the way (the expert opens it only above the block)
    assert (actions[:, 6] > 0.07).all(), (name, actions[:, 6])
    if model.router is not None:  # the router's skill is the expert's on the same ticks: translate
        expert = expert_skills(len(skills), run.period)
        assert (expert == SKILLS.index("translate")).all() and (skills == expert).all(), (name, skills, expert)


def test_the_main_job_repeats_its_stored_run(tmp_path):
    """The Quick start's main job with the shipped sdp_default, seed 0: the outcome, duration and
    skill sequence of the run stored in the results, and the first chunk pinned from it."""
    from sdp_drake.cli import main as cli

    pinned = np.load(FIRST_CHUNK)
    run = first_chunks("sdp_default")
    k = run.model.chunk_size
    np.testing.assert_allclose(run.actions[:k], pinned["actions"], atol=1e-6)
    np.testing.assert_array_equal(run.skills[:k], pinned["skills"])
    out = tmp_path / "sim"
    assert cli(["sim", "--instruction", INSTRUCTION, "--seed", str(SEED), "--out", str(out)]) == 0
    got, stored = json.loads((out / "summary.json").read_text()), json.loads(STORED_MAIN_JOB.read_text())
    assert got["success"] and stored["success"]
    assert got["duration_s"] == pytest.approx(stored["duration_s"], abs=1e-9)
    assert got["skills"] == stored["skills"]
