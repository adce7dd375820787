"""Each ablation row's skill conditioning reaches the model: with the same observation and the
same sampler noise, forcing another skill changes the chunk in every row with skills, and the
rows without a router have no skill to force; the load-balancing weight adds its term to the loss;
the skill gain scales W2_z exactly, and at 0 no forced skill reaches the chunk; skill guidance
extrapolates from the router's chunk through the forced one, and leaves every other chunk as it was.
(tests/policy/test_train_config.py only checks that every row trains a step.)"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.config import make_config
from sdp_drake.policy.data import Normalizer
from sdp_drake.policy.model import SdpModel
from sdp_drake.policy.skill_gain import guide_forced_skills, scale_skill_ffn, write_guided_checkpoint
from sdp_drake.policy.train_config import load_train_config

ABLATION = Path(__file__).resolve().parents[2] / "configs" / "train" / "ablation"
PROPRIO_DIM = 8
WITH_SKILLS = ("skill", "sdp", "sdp_add", "sdp_concat", "sdp_film", "sdp_paper")
WITHOUT = ("dp", "lcdp", "prior")


def row_model(row: str) -> SdpModel:
    """The row's model at the tiny preset, its weights perturbed so that no zero-initialised layer
    (the AdaLN controller, the skill FFN's output) hides what conditions it."""
    cfg, _ = load_train_config(ABLATION / f"{row}.yaml")
    fields = {k: v for k, v in cfg.policy_overrides([], blocks=[]).items() if not k.startswith("aux")}
    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    normalizers = {"actions": Normalizer.fit(rng.normal(0.3, 0.2, (200, 7)), "minmax"),
                   "proprio": Normalizer.fit(rng.normal(-0.1, 0.5, (200, PROPRIO_DIM)), "minmax")}
    model = SdpModel(make_config("tiny", cfg.variant, **fields), PROPRIO_DIM, normalizers)
    noise = torch.Generator().manual_seed(1)
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.2 * torch.randn(p.shape, generator=noise))
    return model.eval()


def denoised(model: SdpModel, skill: int | None) -> np.ndarray:
    """The denoiser's output (before any clamping) on one fixed observation and noisy chunk, the
    router's choice replaced by ``skill``."""
    rng = np.random.default_rng(3)
    static = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    wrist = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    proprio = rng.normal(-0.1, 0.5, PROPRIO_DIM).astype(np.float32)
    with torch.no_grad():
        s, w, p = model.observation_tensors(static, wrist, proprio)
        forced = None if skill is None else torch.tensor([skill])
        cond = model.encode(s, w, p, ["put the red block in the bin"], forced)
        x = torch.randn(1, model.chunk_size, 7, generator=torch.Generator().manual_seed(7))
        return model.denoise(x, torch.tensor([1.0]), cond).numpy()


@pytest.mark.parametrize("row", WITH_SKILLS)
def test_forcing_another_skill_changes_the_chunk(row: str) -> None:
    model = row_model(row)
    assert model.cfg.model.skill_cond == {"sdp_add": "add", "sdp_concat": "concat", "sdp_film": "film"}.get(row, "ffn")
    outputs = [denoised(model, s) for s in range(8)]
    np.testing.assert_array_equal(denoised(model, 2), outputs[2])  # the same skill: the same output
    scale = np.abs(outputs[0]).mean()
    gaps = [np.abs(outputs[s] - outputs[0]).mean() / scale for s in range(1, 8)]
    # every other skill moves it, by at least 1e-4 of its size with these random weights,
    # where an unconditioned model gives the same output bit for bit
    assert min(gaps) > 1e-4, (row, gaps)


@pytest.mark.parametrize("row", WITHOUT)
def test_rows_without_a_router_have_no_skill_to_force(row: str) -> None:
    model = row_model(row)
    assert model.router is None
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="no skills"):
        model.predict_chunk(image, image, np.zeros(PROPRIO_DIM, np.float32), "put the red block in the bin",
                            skill_override=1)


def test_the_balance_weight_adds_its_term_to_the_loss() -> None:
    losses = {}
    for row in ("sdp_paper", "sdp_paper_balance"):
        model = row_model(row).train()
        g = torch.Generator().manual_seed(5)
        k = model.chunk_size
        batch = {"static": torch.rand(4, 3, 32, 32, generator=g), "wrist": torch.rand(4, 3, 32, 32, generator=g),
                 "proprio": torch.randn(4, PROPRIO_DIM, generator=g), "actions": torch.randn(4, k, 7, generator=g),
                 "instruction": ["put the red block in the bin"] * 4}
        losses[row] = model(batch, torch.full((4,), 0.5), torch.randn(4, k, 7, generator=g))
    plain, balanced = losses["sdp_paper"], losses["sdp_paper_balance"]
    assert "balance" not in plain and balanced["balance"] > 0
    weight = row_model("sdp_paper_balance").cfg.optim.router_balance_weight
    assert weight == 0.01
    torch.testing.assert_close(balanced["loss"] - plain["loss"], weight * balanced["balance"])


def test_the_skill_gain_scales_the_skill_ffn_and_zero_switches_it_off() -> None:
    model = row_model("sdp")
    z = torch.randn(2, model.dit.hyper.width, generator=torch.Generator().manual_seed(4))
    with torch.no_grad():
        before = model.dit.hyper(z)
        scale_skill_ffn(model, 2.5)
        after = model.dit.hyper(z)
    for (w1, w2), (v1, v2) in zip(before, after):
        torch.testing.assert_close(v1, w1)  # W1_z as it was
        torch.testing.assert_close(v2, 2.5 * w2)  # W2_z, and so the skill FFN's output, 2.5 times
    scale_skill_ffn(model, 0.0)
    # with the skill FFN off, a forced skill no longer reaches the chunk: every skill gives one output
    outputs = [denoised(model, s) for s in range(8)]
    for out in outputs[1:]:
        np.testing.assert_array_equal(out, outputs[0])


@pytest.mark.parametrize("row", ("sdp_add", "dp"))
def test_rows_without_a_skill_ffn_have_no_gain_to_set(row: str) -> None:
    with pytest.raises(ValueError, match="no skill FFN"):
        scale_skill_ffn(row_model(row), 2.0)


def test_a_negative_gain_is_refused() -> None:
    with pytest.raises(ValueError, match=">= 0"):
        scale_skill_ffn(row_model("sdp"), -1.0)


def sampled(model: SdpModel, forced: int | None, weight: float, steps: int = 1) -> tuple[np.ndarray, int]:
    """One chunk sampled from a fixed observation and sampler noise, the skill guided by ``weight``,
    and the skill it ran. At one step the sampler returns the denoiser's output D itself."""
    guide_forced_skills(model, weight)
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, (32, 32, 3), dtype=np.uint8)
    s, w, p = model.observation_tensors(image, image, rng.normal(-0.1, 0.5, PROPRIO_DIM).astype(np.float32))
    override = None if forced is None else torch.tensor([forced])
    x, routed = model.sample(s, w, p, ["put the red block in the bin"], override, torch.Generator().manual_seed(9),
                             steps)
    return x.numpy(), int(routed.index)


def test_skill_guidance_extrapolates_from_the_routers_chunk_through_the_forced_one() -> None:
    model = row_model("sdp")
    routed, chosen = sampled(model, None, 1.0)
    other = (chosen + 1) % 8
    at = {w: sampled(model, other, w)[0] for w in (0.0, 1.0, 3.0)}
    np.testing.assert_array_equal(at[0.0], routed)  # w = 0: the router's chunk
    assert np.abs(at[1.0] - routed).mean() > 1e-4  # w = 1: the forced skill's chunk, another one
    # D_router + w (D_forced - D_router), the closed form at one sampler step
    np.testing.assert_allclose(at[3.0], routed + 3.0 * (at[1.0] - routed), rtol=1e-5, atol=1e-5)
    # forcing the router's own skill, or nothing, is the router's chunk at any weight, over every step
    free = sampled(model, None, 1.0, steps=4)[0]
    for forced in (chosen, None):
        np.testing.assert_array_equal(sampled(model, forced, 3.0, steps=4)[0], free)


def test_a_guided_checkpoint_keeps_its_weight_and_bad_weights_are_refused(tiny_checkpoint, tmp_path) -> None:
    out = write_guided_checkpoint(tiny_checkpoint, 2.5, tmp_path / "guided.safetensors")
    assert load_policy(out).cfg.model.skill_guidance == 2.5 and load_policy(tiny_checkpoint).cfg.model.skill_guidance == 1.0
    with pytest.raises(FileExistsError):
        write_guided_checkpoint(tiny_checkpoint, 2.0, out)
    with pytest.raises(ValueError, match="skill_guidance must be a finite number >= 0"):
        guide_forced_skills(row_model("sdp"), -1.0)
    with pytest.raises(ValueError, match="no router"):
        guide_forced_skills(row_model("lcdp"), 2.0)
