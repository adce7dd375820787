"""The EDM sampler and loss against closed-form Gaussian mixtures and diffusers."""

from __future__ import annotations

import math

import pytest
import torch

from sdp_drake.policy.diffusion import (
    dpm_solver_1_step,
    edm_scalings,
    exponential_sigmas,
    sample_ddim,
    sample_training_sigmas,
)

MEANS = torch.tensor([-1.0, 1.5])
STDS = torch.tensor([0.1, 0.15])
WEIGHTS = torch.tensor([0.3, 0.7])


def gmm_denoiser(x: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
    """Exact E[x0 | x0 + sigma eps = x] for the 1-D mixture above, elementwise."""
    s2 = sigma.view(-1, *([1] * (x.dim() - 1))).double() ** 2
    xd = x.double().unsqueeze(-1)
    var = STDS.double() ** 2 + s2.unsqueeze(-1)
    logp = torch.log(WEIGHTS.double()) - 0.5 * torch.log(var) - 0.5 * (xd - MEANS.double()) ** 2 / var
    r = torch.softmax(logp, -1)
    post = MEANS.double() + STDS.double() ** 2 / var * (xd - MEANS.double())
    return (r * post).sum(-1).to(x.dtype)


def _sample_gmm(steps: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    return sample_ddim(gmm_denoiser, (20000, 1), exponential_sigmas(steps, 0.001, 80.0), generator=g).flatten()


def test_sampler_with_exact_denoiser_reproduces_gmm() -> None:
    x = _sample_gmm(64)
    left = x < 0.25
    assert abs(left.float().mean().item() - 0.3) < 0.015
    assert abs(x[left].mean().item() - (-1.0)) < 0.02
    assert abs(x[~left].mean().item() - 1.5) < 0.02
    assert abs(x[left].std().item() - 0.1) < 0.02 and abs(x[~left].std().item() - 0.15) < 0.02
    # samples sit on the modes, not between them
    assert ((x - 0.25).abs() < 0.5).float().mean() < 0.002


def test_sampler_error_shrinks_with_steps() -> None:
    """A 1st-order solver: fewer steps blur the modes (N_d = 4 on this sharp mixture is coarse)."""
    errors = []
    for steps in (4, 8, 16, 32):
        x = _sample_gmm(steps)
        left = x < 0.25
        errors.append(abs(x[left].mean().item() + 1.0) + abs(x[~left].mean().item() - 1.5))
    assert all(a > b for a, b in zip(errors, errors[1:])), errors


# A two-mode action distribution inside the normalised actions' range [-1, 1] (sigma_data 0.5).
NARROW_MEANS = torch.tensor([-0.6, 0.6], dtype=torch.float64)
NARROW_STD = 0.05


def narrow_gmm_denoiser(x: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
    """Exact E[x0 | x] for the mixture 0.3 N(-0.6, 0.05^2) + 0.7 N(0.6, 0.05^2), x of shape (B, 1)."""
    var = NARROW_STD**2 + sigma.view(-1, 1, 1).double() ** 2
    xd = x.double().unsqueeze(-1)
    r = torch.softmax(torch.log(WEIGHTS.double()) - 0.5 * (xd - NARROW_MEANS) ** 2 / var, -1)
    return (r * (NARROW_MEANS + NARROW_STD**2 / var * (xd - NARROW_MEANS))).sum(-1).to(x.dtype)


def test_default_four_step_range_keeps_modes_apart_like_sixteen_legacy_steps() -> None:
    """The config's sampling range (ModelConfig.sampling_sigma_*): 4 steps over [0.05, 2.5]
    land on the modes with their weights, as 16 over the training range [0.001, 80] do, where 4
    over [0.001, 80] blend them and starve the smaller mode."""
    from sdp_drake.policy.config import PolicyConfig

    cfg = PolicyConfig()

    def sample(steps: int, lo: float, hi: float) -> tuple[float, float]:
        g = torch.Generator().manual_seed(0)
        x = sample_ddim(narrow_gmm_denoiser, (20000, 1), exponential_sigmas(steps, lo, hi), generator=g).flatten()
        return float((x.abs() < 0.3).float().mean()), float((x < 0).float().mean())  # between, left share

    between, left = sample(4, cfg.model.sampling_sigma_min, cfg.model.sampling_sigma_max)
    assert between < 0.01 and abs(left - 0.3) < 0.02, (between, left)
    between16, left16 = sample(16, cfg.optim.sigma_min, cfg.optim.sigma_max)
    assert between16 < 0.01 and abs(left16 - 0.3) < 0.03, (between16, left16)
    between4, left4 = sample(4, cfg.optim.sigma_min, cfg.optim.sigma_max)
    assert between4 > 0.1 and left4 < 0.2, (between4, left4)


def test_sigma_range_is_checked() -> None:
    from sdp_drake.policy.diffusion import check_sigma_range

    for lo, hi in ((2.5, 0.05), (0.0, 2.5), (1.0, 1.0)):
        with pytest.raises(ValueError, match="0 < sigma_min < sigma_max"):
            exponential_sigmas(4, lo, hi)
        with pytest.raises(ValueError, match="0 < sigma_min < sigma_max"):
            check_sigma_range(lo, hi)


def test_exponential_schedule() -> None:
    s = exponential_sigmas(4, 0.001, 80.0)
    assert s.shape == (5,) and s[-1] == 0
    assert torch.allclose(s[:4].log().diff(), torch.full((3,), (math.log(0.001) - math.log(80.0)) / 3), atol=1e-5)
    assert math.isclose(float(s[0]), 80.0, rel_tol=1e-5) and math.isclose(float(s[3]), 0.001, rel_tol=1e-4)
    with pytest.raises(ValueError, match="denoise_steps must be >= 1"):
        exponential_sigmas(0, 0.001, 80.0)  # would be [0]: the initial noise returned as the sample


def test_dpm_solver_step_is_ddim() -> None:
    x, d = torch.randn(5), torch.randn(5)
    out = dpm_solver_1_step(x, d, 2.0, 0.5)
    # DDIM in sigma space: x' = d + (s'/s)(x - d)
    assert torch.allclose(out, d + 0.25 * (x - d), atol=1e-6)
    assert torch.equal(dpm_solver_1_step(x, d, 2.0, 0.0), d)


def test_matches_diffusers_edm_dpmsolver_order1() -> None:
    diffusers = pytest.importorskip("diffusers")
    sched = diffusers.EDMDPMSolverMultistepScheduler(
        sigma_min=0.001, sigma_max=80.0, sigma_data=0.5, sigma_schedule="exponential", solver_order=1,
        algorithm_type="dpmsolver++", final_sigmas_type="zero", prediction_type="epsilon",
    )
    sched.set_timesteps(4)
    ours = exponential_sigmas(4, 0.001, 80.0)
    assert torch.allclose(sched.sigmas.float(), ours, rtol=1e-5)
    x = torch.randn(64, 1, generator=torch.Generator().manual_seed(1)) * 80.0
    y = x.clone()
    for i, t in enumerate(sched.timesteps):
        s = ours[i]
        d = gmm_denoiser(x, s.expand(x.shape[0]))
        c_skip, c_out, _, _ = edm_scalings(s, 0.5)
        model_output = (gmm_denoiser(y, s.expand(y.shape[0])) - c_skip * y) / c_out  # network output F
        y = sched.step(model_output, t, y).prev_sample
        x = dpm_solver_1_step(x, d, float(s), float(ours[i + 1]))
        assert torch.allclose(x, y, rtol=1e-4, atol=1e-4), f"step {i}"


def test_training_sigmas_truncated_log_logistic() -> None:
    s = sample_training_sigmas(50000, loc=math.log(0.5), scale=0.5, sigma_min=0.001, sigma_max=80.0,
                               generator=torch.Generator().manual_seed(0))
    assert s.min() >= 0.001 and s.max() <= 80.0
    assert abs(s.log().median().item() - math.log(0.5)) < 0.02
    # logistic scale 0.5 -> std of ln sigma = 0.5 * pi / sqrt(3)
    assert abs(s.log().std().item() - 0.5 * math.pi / math.sqrt(3)) < 0.02
    narrow = sample_training_sigmas(1000, loc=0.0, scale=2.0, sigma_min=0.5, sigma_max=2.0)
    assert narrow.min() >= 0.5 and narrow.max() <= 2.0
