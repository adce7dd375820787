"""Self-describing checkpoints.

Policy file (``policy.safetensors``, what inference loads): one safetensors file whose
tensors are the model's state dict (EMA weights; fp32, or fp16 with ``fp16=True``) and whose
string metadata holds ``format`` = "sdp-drake-policy", ``format_version``, ``variant``,
``config`` (JSON of :meth:`PolicyConfig.to_dict`, with its ``config_version``; older versions
load through ``migrate_config``), ``normalizers`` (JSON of the action / proprio statistics),
``proprio_dim``, ``step`` and ``dtype``. The frozen text encoder is not stored:
``config.model.text_encoder`` names it ("minilm" = the bundled all-MiniLM-L6-v2).

Training state (``train_state.pt``, only for ``--resume``): a torch file with the raw and EMA
weights, optimiser state, step and the same metadata, as tensors and plain dicts, lists and
numbers only, so that it loads with ``weights_only=True``. Both are written atomically
(temporary file + ``os.replace``).
"""

from __future__ import annotations

import json
import os
import pickle
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch

from sdp_drake.checkpoint_names import resolve_checkpoint
from sdp_drake.typed_config import ConfigError

from .config import PolicyConfig
from .data import Normalizer
from .model import SdpModel

FORMAT = "sdp-drake-policy"
FORMAT_VERSION = 1


class CheckpointError(ValueError):
    """A file is not a policy checkpoint, or does not fit the model it is loaded into."""


@contextmanager
def staged_replace(*paths: Path) -> Iterator[list[Path]]:
    """Temporary paths beside ``paths`` to write to; on a clean exit each replaces its target.

    The renames come back to back, after every file is complete, so a process killed at any
    moment leaves complete files that belong together (all old or all new), except within the
    microseconds between two renames. On an exception the targets are left untouched."""
    paths = tuple(Path(p) for p in paths)
    tmps = [p.with_name(f".{p.name}.tmp{os.getpid()}") for p in paths]
    try:
        yield tmps
        for tmp, path in zip(tmps, paths):
            os.replace(tmp, path)
    finally:
        for tmp in tmps:
            if tmp.exists():
                tmp.unlink()


def atomic_write(path: Path, write: Any) -> None:
    """``write(tmp_path)`` then rename over ``path``: readers never see a partial file."""
    with staged_replace(Path(path)) as (tmp,):
        write(tmp)


def model_metadata(model: SdpModel, step: int) -> dict[str, str]:
    return {
        "format": FORMAT,
        "format_version": str(FORMAT_VERSION),
        "variant": model.variant,
        "config": json.dumps(model.cfg.to_dict()),
        "normalizers": json.dumps({k: v.to_dict() for k, v in model.normalizers.items()}),
        "proprio_dim": str(model.proprio_dim),
        "step": str(step),
    }


def save_policy(
    model: SdpModel,
    path: str | Path,
    *,
    state_dict: dict[str, torch.Tensor] | None = None,
    step: int = 0,
    fp16: bool = False,
) -> Path:
    """Write the inference checkpoint (``state_dict`` defaults to the model's own)."""
    from safetensors.torch import save_file

    sd = state_dict if state_dict is not None else model.state_dict()
    tensors = {}
    for k, v in sd.items():
        v = v.detach().cpu()
        if fp16 and v.is_floating_point():
            v = v.half()
        tensors[k] = v.contiguous().clone()
    meta = model_metadata(model, step)
    meta["dtype"] = "float16" if fp16 else "float32"
    path = Path(path)
    atomic_write(path, lambda tmp: save_file(tensors, str(tmp), metadata=meta))
    return path


def read_metadata(path: str | Path) -> dict[str, str]:
    """The metadata of a policy checkpoint (a file or a shipped name); CheckpointError if ``path`` is not one."""
    from safetensors import safe_open

    path = resolve_checkpoint(path)
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
    except Exception as exc:  # safetensors raises its own error types for garbage input
        raise CheckpointError(f"{path} is not an sdp-drake policy checkpoint (not a safetensors file: {exc})") from None
    if meta.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not an sdp-drake policy checkpoint (no format={FORMAT!r} metadata)")
    if int(meta.get("format_version", "0")) > FORMAT_VERSION:
        raise CheckpointError(
            f"{path} has checkpoint format version {meta['format_version']}; this code reads up to {FORMAT_VERSION}"
        )
    return meta


def stored_config(path: Path, meta: dict[str, str]) -> PolicyConfig:
    """The config in a checkpoint's metadata, migrated from its version; CheckpointError naming
    the file if it does not fit."""
    try:
        return PolicyConfig.from_dict(json.loads(meta["config"]))
    except ConfigError as exc:
        raise CheckpointError(f"{path}: {exc}") from None


def _check_variant(path: Path, found: str, expected: str | None) -> None:
    if expected is not None and found != expected:
        raise CheckpointError(f"{path} holds a {found!r} policy, not {expected!r}: wrong variant")


def load_policy(path: str | Path, variant: str | None = None, device: str | torch.device = "cpu") -> SdpModel:
    """Rebuild the policy stored in ``path`` (a file or a shipped name; eval mode). ``variant``
    checks what it holds."""
    from safetensors.torch import load_file

    path = resolve_checkpoint(path)
    meta = read_metadata(path)
    _check_variant(path, meta["variant"], variant)
    cfg = stored_config(path, meta)
    normalizers = {k: Normalizer.from_dict(v) for k, v in json.loads(meta["normalizers"]).items()}
    model = SdpModel(cfg, int(meta["proprio_dim"]), normalizers or None)
    _load_state(model, load_file(str(path)), path)
    return model.to(device).eval()


def load_weights_into(model: SdpModel, path: str | Path) -> None:
    """Load the weights of ``path`` into an existing model of the same variant and shape."""
    from safetensors.torch import load_file

    path = resolve_checkpoint(path)
    meta = read_metadata(path)
    _check_variant(path, meta["variant"], model.variant)
    _load_state(model, load_file(str(path)), path)


def _load_state(model: SdpModel, sd: dict[str, torch.Tensor], path: Path) -> None:
    own = model.state_dict()
    missing = sorted(set(own) - set(sd))
    unexpected = sorted(set(sd) - set(own))
    if missing or unexpected:
        raise CheckpointError(
            f"{path} does not fit this {model.variant!r} model: missing {missing[:3]}, unexpected {unexpected[:3]}"
        )
    bad = [k for k in own if own[k].shape != sd[k].shape]
    if bad:
        k = bad[0]
        raise CheckpointError(
            f"{path} does not fit this model: {k} has shape {tuple(sd[k].shape)}, expected {tuple(own[k].shape)}"
        )
    model.load_state_dict({k: v.to(own[k].dtype) for k, v in sd.items()})


# ---------------------------------------------------------------------- training state
def train_state_from_policy(path: str | Path, variant: str | None = None) -> dict[str, Any]:
    """A policy checkpoint read as the part of a training state that ``--init`` uses. It holds
    only the EMA weights (float32 here, whatever it was stored in), so they start both the raw
    and the EMA weights of the new run."""
    from safetensors.torch import load_file

    path = resolve_checkpoint(path)
    meta = read_metadata(path)
    _check_variant(path, meta["variant"], variant)
    weights = {k: v.float() if v.is_floating_point() else v for k, v in load_file(str(path)).items()}
    return {"config": json.loads(meta["config"]), "normalizers": json.loads(meta["normalizers"]),
            "model": weights, "ema": {k: v.clone() for k, v in weights.items()}, "step": int(meta.get("step", 0))}


def save_train_state(path: str | Path, state: dict[str, Any]) -> None:
    state = dict(state, format=FORMAT + "-train", format_version=FORMAT_VERSION)
    atomic_write(Path(path), lambda tmp: torch.save(state, tmp))


def load_train_state(path: str | Path, variant: str | None = None) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no training state at {path} to resume from")
    try:
        # Tensors and plain containers only: a file that would run code when unpickled is refused.
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        raise CheckpointError(f"{path} holds objects other than tensors and plain containers: not an sdp-drake "
                              "training state (refused unread, as loading it could run code)") from None
    except Exception as exc:
        raise CheckpointError(f"{path} is not an sdp-drake training state ({str(exc).splitlines()[0]})") from None
    if not isinstance(state, dict) or state.get("format") != FORMAT + "-train":
        raise CheckpointError(f"{path} is not an sdp-drake training state")
    _check_variant(path, state["variant"], variant)
    return state
