"""Vision-language model: shared conv image encoder + instruction tokens -> transformer -> z_vl."""

from __future__ import annotations

import torch
from torch import nn


def spatial_softmax(features: torch.Tensor, temperature: torch.Tensor | float = 1.0) -> torch.Tensor:
    """Expected image coordinates of each channel's softmax over space: (B, K, H, W) -> (B, K, 2).

    Coordinates (x, y) run from -1 (left / top cell centre) to 1 (right / bottom cell centre).
    """
    b, k, h, w = features.shape
    weights = torch.softmax(features.flatten(2) / temperature, dim=-1).view(b, k, h, w)
    ys = torch.linspace(-1.0, 1.0, h, device=features.device, dtype=weights.dtype)
    xs = torch.linspace(-1.0, 1.0, w, device=features.device, dtype=weights.dtype)
    x = (weights.sum(2) * xs).sum(-1)
    y = (weights.sum(3) * ys).sum(-1)
    return torch.stack([x, y], -1)


class ImageEncoder(nn.Module):
    """Strided convs (trained from scratch), pooled to a token_grid x token_grid map, and
    optionally ``keypoints`` spatial-softmax tokens.

    Shared by the static and the wrist camera; a learned camera embedding tells them apart.
    Input: uint8 or float images (B, 3, H, W) in [0, 255]. Output: (B, token_grid**2 +
    keypoints, width).

    Pooled grid tokens say what is in each region of the image, not where in it: a 4.5 cm block
    is about 5 px of the static camera's 96, less than one cell of the stride-8 feature map. A
    keypoint token carries the expected (x, y) of one learned feature map's softmax over the
    stride-8 map (the last but one conv), as robomimic's and Diffusion Policy's encoders do,
    so positions reach the transformer as numbers with sub-cell precision.
    """

    def __init__(self, channels: tuple[int, ...], width: int, token_grid: int, keypoints: int = 0) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 3
        for i, c in enumerate((*channels, width)):
            k = 5 if i == 0 else 3
            layers += [nn.Conv2d(c_in, c, k, stride=2, padding=k // 2), nn.GroupNorm(min(8, c), c), nn.SiLU()]
            c_in = c
        self.convs = nn.Sequential(*layers[:-2])  # last conv: no norm/activation
        self.token_grid = token_grid
        self.pos = nn.Parameter(torch.zeros(token_grid * token_grid, width))
        self.out_norm = nn.LayerNorm(width)
        nn.init.normal_(self.pos, std=0.02)
        self.keypoint_maps = nn.Conv2d(channels[-1], keypoints, 1) if keypoints else None
        if keypoints:
            self.keypoint_log_temperature = nn.Parameter(torch.zeros(()))
            self.keypoint_embed = nn.Sequential(nn.Linear(2, width), nn.SiLU(), nn.Linear(width, width))
            self.keypoint_id = nn.Parameter(torch.zeros(keypoints, width))
            nn.init.normal_(self.keypoint_id, std=0.02)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = images.float() * (2.0 / 255.0) - 1.0
        mid = self.convs[:-1](x)
        x = self.convs[-1](mid)
        if x.shape[-1] != self.token_grid or x.shape[-2] != self.token_grid:
            x = nn.functional.adaptive_avg_pool2d(x, self.token_grid)
        tokens = x.flatten(2).transpose(1, 2) + self.pos  # (B, token_grid**2, C)
        if self.keypoint_maps is not None:
            xy = spatial_softmax(self.keypoint_maps(mid), self.keypoint_log_temperature.exp())
            tokens = torch.cat([tokens, self.keypoint_embed(xy) + self.keypoint_id], 1)
        return self.out_norm(tokens)


class VisionLanguageModel(nn.Module):
    """z_vl = Phi([proj(f_t(l)), f_img(I_s), f_img(I_w), (proprio token)]).

    ``text_dim`` 0 builds the language-free encoder of the ``dp`` variant.
    ``proprio_dim`` > 0 appends one proprioception token (``dp`` and ``lcdp`` variants).
    Returns the tokens and a validity mask (padding of the instruction is masked out).
    """

    def __init__(
        self,
        *,
        width: int,
        heads: int,
        layers: int,
        channels: tuple[int, ...],
        token_grid: int,
        keypoints: int = 0,
        text_dim: int,
        max_text_tokens: int,
        proprio_dim: int,
        dropout: float,
    ) -> None:
        super().__init__()
        self.image_encoder = ImageEncoder(channels, width, token_grid, keypoints)
        self.camera_embed = nn.Parameter(torch.zeros(2, 1, width))
        self.text_proj = nn.Linear(text_dim, width) if text_dim else None
        self.text_pos = nn.Parameter(torch.zeros(max_text_tokens, width)) if text_dim else None
        self.proprio_proj = (
            nn.Sequential(nn.Linear(proprio_dim, width), nn.SiLU(), nn.Linear(width, width)) if proprio_dim else None
        )
        layer = nn.TransformerEncoderLayer(
            width, heads, int(width * 4), dropout=dropout, activation="gelu", batch_first=True, norm_first=True
        )
        self.transformer = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(width)
        nn.init.normal_(self.camera_embed, std=0.02)
        if self.text_pos is not None:
            nn.init.normal_(self.text_pos, std=0.02)

    def forward(
        self,
        static: torch.Tensor,
        wrist: torch.Tensor,
        text_tokens: torch.Tensor | None = None,
        text_mask: torch.Tensor | None = None,
        proprio: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        b = static.shape[0]
        img = self.image_encoder(torch.cat([static, wrist], 0))  # one conv pass for both cameras
        n_img = img.shape[1]
        img = img.view(2, b, n_img, -1) + self.camera_embed.unsqueeze(1)
        parts = [img[0], img[1]]
        masks = [torch.ones(b, 2 * n_img, dtype=torch.bool, device=static.device)]
        if self.text_proj is not None:
            assert text_tokens is not None and text_mask is not None
            parts.insert(0, self.text_proj(text_tokens) + self.text_pos[: text_tokens.shape[1]])
            masks.insert(0, text_mask)
        if self.proprio_proj is not None:
            assert proprio is not None
            parts.append(self.proprio_proj(proprio).unsqueeze(1))
            masks.append(torch.ones(b, 1, dtype=torch.bool, device=static.device))
        tokens = torch.cat(parts, 1)
        mask = torch.cat(masks, 1)
        out = self.transformer(tokens, src_key_padding_mask=~mask)
        return self.norm(out), mask


def masked_mean(tokens: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean over valid tokens: (B, N, C), (B, N) -> (B, C)."""
    m = mask.unsqueeze(-1).to(tokens.dtype)
    return (tokens * m).sum(1) / m.sum(1).clamp_min(1.0)
