"""Model-level checks: learning a two-mode distribution, the paper preset, Drake-free import."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import pinned_v1_config

from sdp_drake.policy.config import VARIANTS, make_config
from sdp_drake.policy.diffusion import sample_training_sigmas
from sdp_drake.policy.model import SdpModel
from sdp_drake.policy.train import make_optimizer


def test_tiny_model_learns_two_modes_and_weights() -> None:
    torch.manual_seed(0)
    cfg = make_config("tiny", "dp", lr=3e-3, weight_decay=0.0, chunk_size=4, image_size=16)
    model = SdpModel(cfg, proprio_dim=2)
    opt = make_optimizer(model, cfg)
    b, g = 64, torch.Generator().manual_seed(0)
    img = torch.full((b, 3, 16, 16), 128, dtype=torch.uint8)
    batch = dict(static=img, wrist=img, proprio=torch.zeros(b, 2))
    steps = 500
    for i in range(steps):
        for group in opt.param_groups:  # linear decay: the last iterates settle on the weights
            group["lr"] = cfg.optim.lr * (1 - i / steps)
        left = torch.rand(b, generator=g) < 0.3
        x0 = torch.where(left[:, None, None], -0.6, 0.6) * torch.ones(b, 4, 7) + 0.05 * torch.randn(b, 4, 7, generator=g)
        sigma = sample_training_sigmas(b, loc=math.log(0.5), scale=0.5, sigma_min=1e-3, sigma_max=80.0, generator=g)
        loss = model(dict(batch, actions=x0), sigma, torch.randn(b, 4, 7, generator=g))["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    n = 1000
    im = torch.full((n, 3, 16, 16), 128, dtype=torch.uint8)
    x, _ = model.sample(im, im, torch.zeros(n, 2), None, generator=torch.Generator().manual_seed(1))  # N_d = 4
    v = x.mean((1, 2))
    left = v < 0
    assert abs(left.float().mean().item() - 0.3) < 0.08
    assert abs(v[left].mean().item() + 0.6) < 0.12 and abs(v[~left].mean().item() - 0.6) < 0.12
    assert (v.abs() < 0.3).float().mean() < 0.05  # not the mean of the modes


def test_all_variants_build_and_sample() -> None:
    img = torch.randint(0, 255, (2, 3, 32, 32), dtype=torch.uint8)
    sizes = {}
    for v in VARIANTS:
        model = SdpModel(make_config("tiny", v), proprio_dim=8).eval()
        x, routed = model.sample(img, img, torch.zeros(2, 8), ["a", "b"])
        assert x.shape == (2, 10, 7) and torch.isfinite(x).all()
        assert (routed is not None) == (v in ("skill", "sdp"))
        sizes[v] = model.num_parameters()
    assert sizes["dp"] < sizes["lcdp"] <= sizes["prior"] < sizes["skill"] == sizes["sdp"]
    for cond in ("add", "concat", "film"):
        model = SdpModel(make_config("tiny", "sdp", skill_cond=cond), proprio_dim=8).eval()
        x, _ = model.sample(img, img, torch.zeros(2, 8), ["a", "b"])
        assert x.shape == (2, 10, 7)


def test_sample_steps_zero_fails_instead_of_meaning_the_default() -> None:
    img = torch.randint(0, 255, (1, 3, 32, 32), dtype=torch.uint8)
    model = SdpModel(make_config("tiny", "sdp"), proprio_dim=8).eval()
    with pytest.raises(ValueError, match="denoise_steps must be >= 1, got 0"):
        model.sample(img, img, torch.zeros(1, 8), ["a"], steps=0)


def test_sampling_range_new_default_legacy_checkpoints_and_override(monkeypatch) -> None:
    """New configs sample over [0.05, 2.5]; a config saved before the sampling fields existed
    keeps sampling over its training range (as when it was evaluated); ``sigma_range`` replaces
    either. Checked on the sigmas the model hands its sampler."""
    import sdp_drake.policy.model as model_module
    from sdp_drake.policy.config import PolicyConfig

    seen = []

    def spy(denoiser, shape, sigmas, **kwargs):
        seen.append([round(float(s), 4) for s in sigmas])
        return torch.zeros(shape)

    monkeypatch.setattr(model_module, "sample_ddim", spy)
    img = torch.randint(0, 255, (1, 3, 32, 32), dtype=torch.uint8)
    new = make_config("tiny", "sdp")
    old = {k: v for k, v in pinned_v1_config().items() if not k.startswith("sampling_sigma")}
    for cfg, sigma_range in ((new, None), (PolicyConfig.from_dict(old), None), (new, (0.1, 1.0))):
        SdpModel(cfg, proprio_dim=8).eval().sample(img, img, torch.zeros(1, 8), ["a"], steps=3,
                                                    sigma_range=sigma_range)
    assert seen == [[2.5, 0.3536, 0.05, 0.0], [80.0, 0.2828, 0.001, 0.0], [1.0, 0.3162, 0.1, 0.0]]
    assert PolicyConfig.from_dict(new.to_dict()) == new
    with pytest.raises(ValueError, match="0 < sigma_min < sigma_max"):
        make_config("tiny", "sdp", sampling_sigma_min=3.0)


def test_paper_preset_forward() -> None:
    cfg = make_config("paper", "sdp")
    assert cfg.model.dit_blocks == 12 and cfg.model.image_size == 224
    torch.manual_seed(0)
    model = SdpModel(cfg, proprio_dim=8)
    img = torch.randint(0, 255, (1, 3, 224, 224), dtype=torch.uint8)
    batch = dict(static=img, wrist=img, proprio=torch.zeros(1, 8), actions=torch.zeros(1, 10, 7),
                 instruction=["put the bowl on the plate"])
    with torch.no_grad():
        out = model(batch, torch.ones(1), torch.randn(1, 10, 7))
    assert torch.isfinite(out["loss"])
    assert model.num_parameters() > 100e6


def test_policy_imports_without_drake() -> None:
    code = ("import sys; import sdp_drake.policy.model, sdp_drake.policy.train, sdp_drake.policy.checkpoint; "
            "assert 'pydrake' not in sys.modules, 'pydrake imported'")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr


def test_predict_chunk_validates_inputs() -> None:
    model = SdpModel(make_config("tiny", "prior"), proprio_dim=8).eval()
    img = np.zeros((64, 64, 3), np.uint8)
    actions, skill, scores = model.predict_chunk(img, img, np.zeros(8), "go")
    assert actions.shape == (10, 7) and skill == -1 and not scores.any()
    for bad in (dict(proprio=np.zeros(3)), dict(static=np.zeros((64, 64), np.uint8)),
                dict(static=np.zeros((64, 64, 3), np.float32)), dict(skill=2)):
        try:
            model.predict_chunk(bad.get("static", img), img, bad.get("proprio", np.zeros(8)), "go",
                                skill_override=bad.get("skill"))
        except ValueError:
            continue
        raise AssertionError(f"accepted {bad}")


def _fit_head(model: SdpModel, scenes, loss: str, steps: int, g: torch.Generator) -> None:
    """``steps`` optimiser steps on the ``loss`` term alone, batches of 32 from ``scenes(n)``."""
    opt = make_optimizer(model, model.cfg)
    for _ in range(steps):
        value = model(scenes(32), torch.ones(32), torch.randn(32, model.cfg.model.chunk_size, 7, generator=g))[loss]
        opt.zero_grad()
        value.backward()
        opt.step()


def test_state_head_learns_a_position_only_the_image_shows() -> None:
    """The auxiliary head reads the VLM's image tokens (after the instruction's, in lcdp) and
    trains the image encoder: it learns where a bright square sits in the static image."""
    torch.manual_seed(0)
    cfg = make_config("tiny", "lcdp", image_size=16, lr=3e-3, weight_decay=0.0, aux_state_columns=(0,))
    model = SdpModel(cfg, proprio_dim=2)
    g = torch.Generator().manual_seed(0)

    def scenes(n: int) -> dict:
        col = torch.randint(0, 13, (n,), generator=g)
        img = torch.zeros(n, 3, 16, 16, dtype=torch.uint8)
        for i, c in enumerate(col.tolist()):
            img[i, :, 6:10, c : c + 4] = 255
        return dict(static=img, wrist=torch.zeros_like(img), proprio=torch.zeros(n, 2), instruction=["go"] * n,
                    actions=torch.zeros(n, cfg.model.chunk_size, 7), aux=(col.float() / 6 - 1).unsqueeze(1))

    b = scenes(16)
    out = model(b, torch.ones(16), torch.randn(16, cfg.model.chunk_size, 7, generator=g))
    out["aux"].backward()
    assert model.vlm.image_encoder.convs[0].weight.grad.abs().sum() > 0  # the encoder learns from it
    assert all(p.grad is None for p in model.dit.parameters())  # the denoiser does not
    _fit_head(model, scenes, "aux", 300, g)
    test = scenes(200)
    with torch.no_grad():
        cond = model.encode(test["static"], test["wrist"], test["proprio"], test["instruction"])
        err = model.state_head(cond.image_tokens) - test["aux"]
    assert float((err**2).mean()) < 0.05 * float(test["aux"].var())  # explains > 95% of the variance
    assert SdpModel(make_config("tiny", "lcdp"), proprio_dim=2).state_head is None


def test_aux_condition_feeds_the_head_prediction_to_the_denoiser_only() -> None:
    torch.manual_seed(0)
    cfg = make_config("tiny", "lcdp", aux_state_columns=(0, 1), aux_condition=True)
    model = SdpModel(cfg, proprio_dim=2)
    with torch.no_grad():  # as if trained: the DiT's zero-initialised AdaLN layers pass the condition on
        for p in model.dit.parameters():
            if not p.any():
                p.normal_(std=0.02)
    img = torch.randint(0, 255, (4, 3, 32, 32), dtype=torch.uint8)
    batch = dict(static=img, wrist=img, proprio=torch.zeros(4, 2), instruction=["go"] * 4,
                 actions=torch.zeros(4, cfg.model.chunk_size, 7), aux=torch.zeros(4, 2))
    noise = torch.randn(4, cfg.model.chunk_size, 7)
    plain = SdpModel(cfg.updated(aux_condition=False), proprio_dim=2)
    plain.load_state_dict(model.state_dict(), strict=False)
    # zero-initialised: the same losses as without the conditioning (a warm restart is seamless)
    assert torch.allclose(model(batch, torch.ones(4), noise)["sm"], plain(batch, torch.ones(4), noise)["sm"])
    model(batch, torch.ones(4), noise)["sm"].backward()
    assert model.state_cond[2].weight.grad.abs().sum() > 0  # the denoiser learns to read it
    assert all(p.grad is None for p in model.state_head.parameters())  # but does not train the head
    torch.nn.init.normal_(model.state_cond[2].weight)
    with torch.no_grad():
        a = model.encode(img, img, torch.zeros(4, 2), ["go"] * 4).prepared
        model.state_head.mlp[2].bias += 1.0  # another predicted state
        b = model.encode(img, img, torch.zeros(4, 2), ["go"] * 4).prepared
    assert not torch.allclose(a.cond_static, b.cond_static)
    with pytest.raises(ValueError, match="aux_condition needs"):
        make_config("tiny", "lcdp", aux_condition=True)


def test_target_head_reads_the_position_of_the_block_the_instruction_names() -> None:
    """Two squares, red and blue, at random columns; the instruction names one. The target
    head must say where the named one is: the images alone cannot tell it, nor can the
    instruction alone. Its prediction conditions the denoiser, as aux_condition's does."""
    torch.manual_seed(0)
    cfg = make_config("tiny", "lcdp", image_size=16, lr=3e-3, weight_decay=0.0, aux_state_columns=(0, 1, 2, 3),
                      target_blocks=("red", "blue"))
    model = SdpModel(cfg, proprio_dim=2)
    g = torch.Generator().manual_seed(0)

    def scenes(n: int) -> dict:
        cols = torch.randint(0, 13, (n, 2), generator=g)
        named = torch.randint(0, 2, (n,), generator=g)
        img = torch.zeros(n, 3, 16, 16, dtype=torch.uint8)
        for i, (red, blue) in enumerate(cols.tolist()):
            img[i, 0, 2:6, red : red + 4] = 255
            img[i, 2, 10:14, blue : blue + 4] = 255
        target = torch.zeros(n, 4)
        target[:, 0] = cols[torch.arange(n), named].float() / 6 - 1
        mask = torch.tensor([1.0, 0.0, 0.0, 0.0]).expand(n, 4)  # x of one slot; the rest left out
        said = [f"push the {('red', 'blue')[k]} block" for k in named.tolist()]
        return dict(static=img, wrist=torch.zeros_like(img), proprio=torch.zeros(n, 2), instruction=said,
                    actions=torch.zeros(n, cfg.model.chunk_size, 7), target=target, target_mask=mask)

    b = scenes(16)
    out = model(b, torch.ones(16), torch.randn(16, cfg.model.chunk_size, 7, generator=g))
    b["target"][:, 1:] = 5.0  # slots the instruction does not name do not count
    assert torch.equal(out["target"], model(b, torch.ones(16), torch.randn(16, cfg.model.chunk_size, 7, generator=g))["target"])
    out["target"].backward()
    assert model.vlm.image_encoder.convs[0].weight.grad.abs().sum() > 0
    assert all(p.grad is None for p in model.dit.parameters())  # the denoiser reads it, does not train it
    _fit_head(model, scenes, "target", 400, g)
    test = scenes(200)
    with torch.no_grad():
        cond = model.encode(test["static"], test["wrist"], test["proprio"], test["instruction"])
    err = cond.target[:, 0] - test["target"][:, 0]
    # a head blind to the instruction could do no better than the two columns' mean: 50% of the variance left
    assert float((err**2).mean()) < 0.1 * float(test["target"][:, 0].var())
    torch.nn.init.normal_(model.target_cond[2].weight)
    with torch.no_grad():
        a = model.encode(test["static"][:4], test["wrist"][:4], test["proprio"][:4], test["instruction"][:4]).prepared
        model.target_head.mlp[2].bias += 1.0
        b2 = model.encode(test["static"][:4], test["wrist"][:4], test["proprio"][:4], test["instruction"][:4]).prepared
    assert not torch.allclose(a.cond_static, b2.cond_static)
    assert SdpModel(make_config("tiny", "lcdp"), proprio_dim=2).target_head is None
