"""The image encoder's spatial-softmax keypoint tokens against closed-form coordinates."""

from __future__ import annotations

import torch

from sdp_drake.policy.config import make_config
from sdp_drake.policy.model import SdpModel
from sdp_drake.policy.vlm import ImageEncoder, spatial_softmax


def test_spatial_softmax_finds_a_peak_and_centres_a_flat_map() -> None:
    f = torch.zeros(1, 3, 12, 9)
    f[0, 0, 3, 7] = 60.0  # one sharp peak: its cell centre
    f[0, 1, 5, 2] = f[0, 1, 5, 4] = 60.0  # two equal peaks: their midpoint
    xy = spatial_softmax(f)
    assert torch.allclose(xy[0, 0], torch.tensor([-1 + 2 * 7 / 8, -1 + 2 * 3 / 11]), atol=1e-5)
    assert torch.allclose(xy[0, 1], torch.tensor([-1 + 2 * 3 / 8, -1 + 2 * 5 / 11]), atol=1e-5)
    assert torch.allclose(xy[0, 2], torch.zeros(2), atol=1e-6)  # flat: the image centre
    # a high temperature flattens the peak towards the centre, a low one sharpens it
    assert xy[0, 0].norm() > spatial_softmax(f, 30.0)[0, 0].norm() > spatial_softmax(f, 1e4)[0, 0].norm()


def test_keypoint_follows_a_small_object_across_the_image() -> None:
    torch.manual_seed(0)
    enc = ImageEncoder((8, 16), 32, token_grid=2, keypoints=4)

    def image(col: int) -> torch.Tensor:
        img = torch.zeros(1, 3, 32, 32)
        img[0, 0, 14:18, col : col + 4] = 255.0  # a 4 px red square on black
        return img

    def features(img: torch.Tensor) -> torch.Tensor:  # the stride-4 map the keypoints read
        return enc.convs[:-1](img * (2.0 / 255.0) - 1.0)

    with torch.no_grad():
        # keypoint 0 reads the channel that tells the square from the background best (the
        # convs are translation-equivariant: the same channel responds wherever the square is)
        diff = features(image(6))[0] - features(torch.zeros(1, 3, 32, 32))[0]
        ch = diff.abs().amax((1, 2)).argmax()
        enc.keypoint_maps.weight.zero_()
        enc.keypoint_maps.bias.zero_()
        enc.keypoint_maps.weight[0, ch] = 40.0 * torch.sign(diff[ch].flatten()[diff[ch].abs().argmax()])
        x = [spatial_softmax(enc.keypoint_maps(features(image(c))))[0, 0, 0].item() for c in (6, 20)]
        tokens = [enc(image(c)) for c in (6, 20)]
    assert x[0] < -0.2 and x[1] > 0.2  # left of the centre, then right of it
    assert tokens[0].shape == (1, 2 * 2 + 4, 32)
    assert not torch.allclose(tokens[0][0, 4], tokens[1][0, 4])  # the keypoint token moves with it


def test_model_with_keypoints_has_more_image_tokens_and_samples() -> None:
    cfg = make_config("tiny", "sdp", keypoints=3)
    assert cfg.model.num_image_tokens == cfg.model.token_grid**2 + 3
    model = SdpModel(cfg, proprio_dim=8).eval()
    static = torch.randint(0, 255, (2, 3, cfg.model.image_size, cfg.model.image_size), dtype=torch.uint8)
    assert model.vlm.image_encoder(static).shape[1] == cfg.model.num_image_tokens
    plain = SdpModel(make_config("tiny", "sdp"), proprio_dim=8)
    extra = set(model.state_dict()) - set(plain.state_dict())
    assert extra and all("keypoint" in k for k in extra)  # only new parameters: warm starts load
    assert not set(plain.state_dict()) - set(model.state_dict())
    chunk, _ = model.sample(static, static, torch.zeros(2, 8), ["pick up the red block"] * 2)
    assert chunk.shape == (2, cfg.model.chunk_size, cfg.model.action_dim) and torch.isfinite(chunk).all()
