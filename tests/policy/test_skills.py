"""Router, skill prompts, generated FFN weights and the orthogonality loss."""

from __future__ import annotations

import torch

from sdp_drake.policy.config import make_config
from sdp_drake.policy.dit import SkillHyperNetwork
from sdp_drake.policy.model import SdpModel
from sdp_drake.policy.prompts import orthogonality_loss
from sdp_drake.policy.router import SkillRouter
from sdp_drake.skills import SKILLS


def test_router_top1_passes_gradient_to_router_mlp() -> None:
    torch.manual_seed(0)
    router = SkillRouter(16, 8)
    pooled = torch.randn(4, 16)
    p = torch.randn(8, 16)
    out = router(pooled, p)
    assert out.index.shape == (4,) and torch.equal(out.index, out.scores.argmax(-1))
    # only the selected prompt (scaled by its weight) contributes
    expected = out.scores.max(-1).values.unsqueeze(-1) * p[out.index]
    assert torch.allclose(out.z, expected)
    out.z.pow(2).sum().backward()
    for param in router.mlp.parameters():
        assert param.grad is not None and param.grad.abs().sum() > 0


def test_forced_skill_overrides_router() -> None:
    torch.manual_seed(0)
    router = SkillRouter(16, 8)
    pooled, p = torch.randn(3, 16), torch.randn(8, 16)
    free = router(pooled, p)
    forced_idx = torch.tensor([(int(free.index[0]) + 1) % 8, -1, 2])
    out = router(pooled, p, forced_idx)
    assert out.index.tolist() == [forced_idx[0].item(), free.index[1].item(), 2]
    assert torch.allclose(out.z[1], free.z[1])
    assert torch.allclose(out.z[0], free.scores[0].max() * p[forced_idx[0]])


def test_generated_ffn_weights_change_with_skill() -> None:
    torch.manual_seed(0)
    hyper = SkillHyperNetwork(width=16, rank=4, hidden=8, blocks=2)
    z = torch.randn(2, 16)
    w = hyper(z)
    assert len(w) == 2 and w[0][0].shape == (2, 16, 8) and w[0][1].shape == (2, 4, 16)
    assert not torch.allclose(w[0][0][0], w[0][0][1]) and not torch.allclose(w[1][1][0], w[1][1][1])
    # the same skill gives the same weights
    w_again = hyper(z)
    assert torch.equal(w[0][0], w_again[0][0])


def test_model_ffn_weights_follow_the_selected_skill() -> None:
    torch.manual_seed(0)
    model = SdpModel(make_config("tiny", "sdp"), proprio_dim=8).eval()
    img = torch.randint(0, 255, (1, 3, 32, 32), dtype=torch.uint8)
    prop = torch.zeros(1, 8)
    conds = [model.encode(img, img, prop, ["pick"], torch.tensor([k])) for k in (0, 3)]
    assert [int(c.router.index[0]) for c in conds] == [0, 3]
    w0, w3 = (c.prepared.skill_weights[0][0] for c in conds)
    assert not torch.allclose(w0, w3)
    x = torch.randn(1, model.chunk_size, 7)
    s = torch.ones(1)
    # make the skill FFN matter (gates are zero-initialised) and check the output changes
    torch.nn.init.normal_(model.dit.adaln.weight, std=0.1)
    torch.nn.init.normal_(model.dit.out.weight, std=0.1)
    d0, d3 = (model.denoise(x, s, c) for c in conds)
    assert not torch.allclose(d0, d3)


def test_orthogonality_loss() -> None:
    eye = torch.eye(8, 32) * 3.0
    assert orthogonality_loss(eye).abs().item() < 1e-7
    p = torch.randn(8, 32)
    u = torch.nn.functional.normalize(p, dim=-1)
    full = sum(float(u[i] @ u[j]) for i in range(8) for j in range(8)) / 64
    # the paper's sum over all i, j minus the constant diagonal 8/64
    assert abs(orthogonality_loss(p).item() - (full - 8 / 64)) < 1e-5
    same = torch.ones(8, 32)
    assert abs(orthogonality_loss(same).item() - 56 / 64) < 1e-5
    # squared cosines: the same closed form with cos^2; zero for orthogonal prompts
    full2 = sum(float(u[i] @ u[j]) ** 2 for i in range(8) for j in range(8)) / 64
    assert abs(orthogonality_loss(p, "cos2").item() - (full2 - 8 / 64)) < 1e-5
    assert orthogonality_loss(eye, "cos2").item() < 1e-7
    # two antipodal groups of 4: the paper's form reaches its minimum -1/8 there, as low as any
    # configuration gets, while the squared form is at its maximum 56/64
    v = torch.randn(32)
    antipodal = torch.stack([v if i % 2 else -v for i in range(8)])
    assert abs(orthogonality_loss(antipodal).item() + 1 / 8) < 1e-6
    assert orthogonality_loss(p).item() > -1 / 8 - 1e-6
    assert abs(orthogonality_loss(antipodal, "cos2").item() - 56 / 64) < 1e-5


def test_prompt_ensemble_uses_all_skills_and_templates() -> None:
    sdp = SdpModel(make_config("tiny", "sdp"), proprio_dim=8)
    one = SdpModel(make_config("tiny", "skill"), proprio_dim=8)
    assert sdp.prompts.text_features.shape == (len(SKILLS), 384)
    assert torch.allclose(sdp.prompts.text_features.norm(dim=-1), torch.ones(8), atol=1e-5)
    assert not torch.allclose(sdp.prompts.text_features, one.prompts.text_features)
    cos = one.prompts.text_features @ one.prompts.text_features.T
    assert cos[3, 6] > 0.8  # "move up" vs "move down": why L_orth is needed


def test_router_balance_loss_is_one_when_uniform_and_s_when_collapsed():
    import pytest
    import torch

    from sdp_drake.policy.model import router_balance_loss

    uniform = torch.full((16, 8), 1 / 8)
    index = torch.arange(16) % 8
    assert float(router_balance_loss(uniform, index)) == pytest.approx(1.0)
    collapsed = torch.zeros(16, 8)
    collapsed[:, 3] = 1.0
    assert float(router_balance_loss(collapsed, torch.full((16,), 3))) == pytest.approx(8.0)


def test_skill_label_loss_is_the_cross_entropy_of_labelled_rows() -> None:
    """The supervised-router term against F.nll_loss on the router's own log-softmax: unlabelled
    rows (-1) contribute nothing, and the sum is divided by the whole local batch."""
    torch.manual_seed(0)
    model = SdpModel(make_config("tiny", "sdp", skill_label_weight=0.5, router_balance_weight=0.0), proprio_dim=8)
    b = 4
    img = torch.randint(0, 255, (b, 3, 32, 32), dtype=torch.uint8)
    labels = torch.tensor([2, -1, 5, 5])
    batch = dict(static=img, wrist=img, proprio=torch.zeros(b, 8), actions=torch.zeros(b, 10, 7),
                 instruction=["pick up the red block"] * b, skills=labels)
    sigma, noise = torch.ones(b), torch.zeros(b, 10, 7)
    out = model(batch, sigma, noise)
    cond = model.encode(img, img, batch["proprio"], batch["instruction"])
    logp = cond.router.logits.log_softmax(-1)
    expected = -(logp[0, 2] + logp[2, 5] + logp[3, 5]) / b
    assert abs(float(out["skill_ce"] - expected)) < 1e-6
    no_labels = model({**batch, "skills": torch.full((b,), -1)}, sigma, noise)
    assert float(no_labels["skill_ce"]) == 0.0
    assert abs(float(out["loss"] - no_labels["loss"]) - 0.5 * float(expected)) < 1e-5
