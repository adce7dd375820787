"""EDM diffusion: preconditioning, training noise levels, the score-matching loss and the
"ddim" sampler of the MoDE/BESO line of work (DPM-Solver-1 in sigma space).

Conventions: x_sigma = x_0 + sigma * eps; the denoiser D(x, sigma) estimates E[x_0 | x_sigma];
the network F is wrapped as D = c_skip x + c_out F(c_in x, c_noise).
"""

from __future__ import annotations

import math
from typing import Callable

import torch

Denoiser = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]  # D(x, sigma) -> x0 estimate


def edm_scalings(
    sigma: torch.Tensor, sigma_data: float
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """(c_skip, c_out, c_in, c_noise) of Karras et al. 2022."""
    s2 = sigma**2
    sd2 = sigma_data**2
    c_skip = sd2 / (s2 + sd2)
    c_out = sigma * sigma_data / (s2 + sd2).sqrt()
    c_in = 1.0 / (s2 + sd2).sqrt()
    c_noise = sigma.log() / 4.0
    return c_skip, c_out, c_in, c_noise


def sample_training_sigmas(
    n: int,
    *,
    loc: float,
    scale: float,
    sigma_min: float,
    sigma_max: float,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """Log-logistic sigmas (ln sigma ~ Logistic(loc, scale)) truncated to [sigma_min, sigma_max].

    Sampled exactly by inverting the CDF on the truncated uniform range.
    """
    lo = torch.sigmoid(torch.tensor((math.log(sigma_min) - loc) / scale))
    hi = torch.sigmoid(torch.tensor((math.log(sigma_max) - loc) / scale))
    u = torch.rand(n, generator=generator) * (hi - lo) + lo
    return (loc + scale * torch.logit(u)).exp()


def check_sigma_range(sigma_min: float, sigma_max: float) -> None:
    """ValueError unless 0 < sigma_min < sigma_max (a sampler's schedule)."""
    if not 0 < sigma_min < sigma_max:
        raise ValueError(f"the sampler's sigmas need 0 < sigma_min < sigma_max, got {sigma_min} and {sigma_max}")


def exponential_sigmas(steps: int, sigma_min: float, sigma_max: float) -> torch.Tensor:
    """``steps`` log-linearly spaced sigmas from sigma_max to sigma_min, then a final 0."""
    if steps < 1:  # 0 would return [0]: a "sample" that is the initial noise itself
        raise ValueError(f"denoise_steps must be >= 1, got {steps}")
    check_sigma_range(sigma_min, sigma_max)
    s = torch.exp(torch.linspace(math.log(sigma_max), math.log(sigma_min), steps, dtype=torch.float64))
    return torch.cat([s, s.new_zeros(1)]).float()


def dpm_solver_1_step(x: torch.Tensor, denoised: torch.Tensor, sigma: float, sigma_next: float) -> torch.Tensor:
    """x <- (s'/s) x - expm1(-h) D, h = ln(s/s'); straight to D when s' = 0."""
    if sigma_next == 0:
        return denoised
    h = math.log(sigma) - math.log(sigma_next)
    return (sigma_next / sigma) * x - math.expm1(-h) * denoised


@torch.no_grad()
def sample_ddim(
    denoiser: Denoiser,
    shape: tuple[int, ...],
    sigmas: torch.Tensor,
    *,
    generator: torch.Generator | None = None,
    device: torch.device | str = "cpu",
    x_init: torch.Tensor | None = None,
) -> torch.Tensor:
    """Deterministic DPM-Solver-1 from x = randn * sigmas[0] down the given schedule."""
    x = x_init if x_init is not None else torch.randn(shape, generator=generator).to(device) * float(sigmas[0])
    for i in range(len(sigmas) - 1):
        s, s_next = float(sigmas[i]), float(sigmas[i + 1])
        d = denoiser(x, torch.full((shape[0],), s, device=device))
        x = dpm_solver_1_step(x, d, s, s_next)
    return x


def edm_loss(
    network: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    x0: torch.Tensor,
    sigma: torch.Tensor,
    noise: torch.Tensor,
    sigma_data: float,
) -> torch.Tensor:
    """Denoising score matching with EDM weighting, per sample: (B,).

    lambda(sigma) ||D(x0 + sigma eps) - x0||^2 with lambda = 1 / c_out^2, written in the
    network's output space: ||F(c_in x, c_noise) - (x0 - c_skip x) / c_out||^2.
    ``network(x_in, c_noise)`` is F.
    """
    shape = (-1,) + (1,) * (x0.dim() - 1)
    c_skip, c_out, c_in, c_noise = (c.view(shape) for c in edm_scalings(sigma, sigma_data))
    x = x0 + sigma.view(shape) * noise
    target = (x0 - c_skip * x) / c_out
    pred = network(c_in * x, c_noise.flatten())
    return (pred - target).pow(2).flatten(1).mean(1)
