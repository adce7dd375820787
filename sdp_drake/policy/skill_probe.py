"""Can the expert's primitive skill be read from what a policy already sees?

``sdp`` routes a skill from the mean of its vision-language tokens and conditions the denoiser
on it; ``lcdp`` has no router, but its denoiser cross-attends to the same kind of tokens. If
``lcdp``'s tokens carry the skill as well as ``sdp``'s router picks it, the skill pathway gives
``sdp``'s denoiser no information ``lcdp``'s lacks. :func:`probe_checkpoints` measures that on
demonstration frames labelled with the expert's skills (``sdp-drake diagnose skill-probe``)::

    sdp-drake diagnose skill-probe --checkpoint models/checkpoints/sdp_default.safetensors \
        models/checkpoints/lcdp_scratch.safetensors

Per checkpoint it fits a linear (multinomial logistic) probe from the mean VLM token to the
expert's skill on the frames of the first two thirds of each file's demonstrations and reports
its accuracy on the frames of the last third (``probe``); for a policy with a router, also the
router's top-1 skill against the expert's on the held-out frames, after the best one-to-one
matching (``router``, :func:`sdp_drake.analysis.skill_agreement`), and their normalised mutual
information, which needs no matching (``router_nmi``). Two references without any
policy: the same probe on the raw proprioception (``proprio_probe``: the gripper opening and the
arm pose alone), and always answering the most frequent skill (``majority``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import torch

from sdp_drake.analysis import normalized_mutual_information, skill_agreement
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.data import TrainingEpisode, load_episodes
from sdp_drake.skills import NUM_SKILLS


def split_frames(episodes: Sequence[TrainingEpisode], stride: int, holdout: float) -> tuple[list, list]:
    """(episode, tick) pairs of labelled ticks, every ``stride``-th; the last ``holdout`` of each
    source file's episodes are the held-out set, so no held-out scene was probed in fitting."""
    by_file: dict[str, list[TrainingEpisode]] = {}
    for ep in episodes:
        by_file.setdefault(ep.source.rsplit(":", 1)[0], []).append(ep)
    fit, held = [], []
    for eps in by_file.values():
        cut = len(eps) - max(1, round(holdout * len(eps)))
        for i, ep in enumerate(eps):
            ticks = [t for t in range(0, len(ep.skills), stride) if ep.skills[t] >= 0]
            (fit if i < cut else held).extend((ep, t) for t in ticks)
    if not fit or not held:
        raise ValueError("too few labelled demonstrations to split into fitting and held-out frames")
    return fit, held


def fit_linear_probe(x: np.ndarray, y: np.ndarray, classes: int, weight_decay: float = 1e-3,
                     iterations: int = 300) -> torch.nn.Linear:
    """A multinomial logistic regression on features standardised by their mean and spread
    (folded into the returned layer), fitted with L-BFGS on the full batch."""
    xt = torch.as_tensor(x, dtype=torch.float64)
    mean, std = xt.mean(0), xt.std(0).clamp_min(1e-6)
    z = (xt - mean) / std
    target = torch.as_tensor(y, dtype=torch.long)
    layer = torch.nn.Linear(z.shape[1], classes, dtype=torch.float64)
    torch.nn.init.zeros_(layer.weight)
    torch.nn.init.zeros_(layer.bias)
    opt = torch.optim.LBFGS(layer.parameters(), max_iter=iterations, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        loss = torch.nn.functional.cross_entropy(layer(z), target) + weight_decay * layer.weight.square().sum()
        loss.backward()
        return loss

    opt.step(closure)
    with torch.no_grad():  # fold the standardisation in: W (x - m) / s + b
        w = layer.weight / std
        layer.bias -= (w * mean).sum(1)
        layer.weight.copy_(w)
    return layer


def probe_accuracy(x_fit: np.ndarray, y_fit: np.ndarray, x_held: np.ndarray, y_held: np.ndarray,
                   classes: int) -> float:
    """Held-out accuracy of a linear probe fitted on (``x_fit``, ``y_fit``)."""
    layer = fit_linear_probe(x_fit, y_fit, classes)
    with torch.no_grad():
        pred = layer(torch.as_tensor(x_held, dtype=torch.float64)).argmax(1).numpy()
    return float((pred == y_held).mean())


@torch.inference_mode()
def policy_features(model, frames: Sequence[tuple[TrainingEpisode, int]], batch: int = 64) -> tuple[np.ndarray, np.ndarray | None]:
    """The mean VLM token of each frame and, where the policy routes skills, its top-1 skill."""
    pooled, chosen = [], []
    for i in range(0, len(frames), batch):
        obs = [model.observation_tensors(ep.static[t], ep.wrist[t], ep.proprio[t]) for ep, t in frames[i : i + batch]]
        static, wrist, proprio = (torch.cat(parts) for parts in zip(*obs))
        instructions = None if model.instruction_free else [ep.instruction for ep, _ in frames[i : i + batch]]
        cond = model.encode(static, wrist, proprio, instructions)
        pooled.append(cond.pooled.double().numpy())
        if cond.router is not None:
            chosen.append(cond.router.index.numpy())
    return np.concatenate(pooled), (np.concatenate(chosen) if chosen else None)


def probe_checkpoints(checkpoints: Sequence[str | Path], data: Sequence[str | Path], stride: int = 5,
                      holdout: float = 1 / 3,
                      report: Callable[[str, dict], None] | None = None) -> dict[str, object]:
    """The references (``frames``, ``majority``, ``proprio_probe``) and, under each checkpoint's
    path, its ``variant``, ``probe`` accuracy and (with a router) ``router`` agreement and
    ``router_nmi`` on the held-out frames of ``data``; ``report(checkpoint, entry)`` is called as each one is done."""
    if not data:
        raise ValueError("no demonstrations to probe: pass labelled HDF5 files")
    results: dict[str, object] = {}
    loaded: dict[tuple, list[TrainingEpisode]] = {}  # the demos once per image size and observation layout
    for checkpoint in map(str, checkpoints):
        model = load_policy(checkpoint).eval()
        m = model.cfg.model
        layout = (m.image_size, m.cameras, m.proprio_keys, m.action_dim, m.aux_state_columns)
        if layout not in loaded:
            loaded[layout] = load_episodes(data, model.cfg)
        fit, held = split_frames(loaded[layout], stride, holdout)
        y_fit = np.array([ep.skills[t] for ep, t in fit])
        y_held = np.array([ep.skills[t] for ep, t in held])
        if "majority" not in results:  # the references depend on the frames only, not the policy
            results["frames"] = {"fit": len(fit), "held_out": len(held)}
            results["majority"] = round(float((y_held == np.bincount(y_fit).argmax()).mean()), 3)
            prop_fit = np.stack([ep.proprio[t] for ep, t in fit])
            prop_held = np.stack([ep.proprio[t] for ep, t in held])
            results["proprio_probe"] = round(probe_accuracy(prop_fit, y_fit, prop_held, y_held, NUM_SKILLS), 3)
        x_fit, _ = policy_features(model, fit)
        x_held, routed = policy_features(model, held)
        entry = {"variant": model.variant, "probe": round(probe_accuracy(x_fit, y_fit, x_held, y_held, NUM_SKILLS), 3)}
        if routed is not None:
            entry["router"] = round(skill_agreement(routed, y_held)[0], 3)
            entry["router_nmi"] = round(normalized_mutual_information(routed, y_held), 3)
        results[checkpoint] = entry
        if report is not None:
            report(checkpoint, entry)
    return results
