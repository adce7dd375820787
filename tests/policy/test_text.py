"""The CLIP text-encoder option, from a local directory (tiny random model, offline)."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from sdp_drake.policy.config import make_config
from sdp_drake.policy.model import SdpModel
from sdp_drake.policy.text import FrozenTextEncoder


def make_tiny_clip(path: Path) -> Path:
    from transformers import CLIPTextConfig, CLIPTextModel, CLIPTokenizer

    path.mkdir(parents=True, exist_ok=True)
    letters = "abcdefghijklmnopqrstuvwxyz."
    vocab = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    for ch in letters:
        vocab[ch] = len(vocab)
        vocab[ch + "</w>"] = len(vocab)
    (path / "vocab.json").write_text(json.dumps(vocab))
    (path / "merges.txt").write_text("#version: 0.2\n")
    tok = CLIPTokenizer(str(path / "vocab.json"), str(path / "merges.txt"))
    tok.save_pretrained(path)
    cfg = CLIPTextConfig(vocab_size=len(vocab), hidden_size=32, intermediate_size=64, num_hidden_layers=2,
                         num_attention_heads=2, max_position_embeddings=77, bos_token_id=0, eos_token_id=1,
                         pad_token_id=1)
    torch.manual_seed(0)
    CLIPTextModel(cfg).save_pretrained(path)
    return path


def test_clip_text_encoder_from_local_path(tmp_path: Path) -> None:
    clip_dir = make_tiny_clip(tmp_path / "clip")
    enc = FrozenTextEncoder(str(clip_dir))
    assert enc.is_clip and enc.dim == 32
    emb = enc.sentence_embeddings(["the robot arm is going to roll.", "the robot arm is going to yaw."])
    assert emb.shape == (2, 32) and not torch.allclose(emb[0], emb[1])
    tokens, mask = enc.instruction_tokens(["open the drawer"], 24)
    assert tokens.shape == (1, 24, 32) and mask[0, 0] and not mask[0, -1]

    cfg = make_config("tiny", "sdp", text_encoder=str(clip_dir))
    model = SdpModel(cfg, proprio_dim=8).eval()
    assert model.prompts.text_features.shape == (8, 32)
    img = torch.randint(0, 255, (2, 3, 32, 32), dtype=torch.uint8)
    x, routed = model.sample(img, img, torch.zeros(2, 8), ["open the drawer", "close it"])
    assert x.shape == (2, cfg.model.chunk_size, 7) and routed.scores.shape == (2, 8)
    # frozen encoder weights are not part of the policy
    assert not any(k.startswith("text_encoder") for k in model.state_dict())
