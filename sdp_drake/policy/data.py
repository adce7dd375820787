"""Demonstrations in the LIBERO / robomimic HDF5 layout -> training samples.

Reads, through ``sdp_drake.demos.read_demos`` (the one reader of demo files),
``data/demo_i/{actions, obs/<camera>, obs/<proprio keys>, skills?}`` (and the
``cfg.model.aux_state_columns`` of ``states``, the auxiliary targets, when asked for) and the
instruction from ``data.attrs["problem_info"]["language_instruction"]`` (a per-demo attr
``language_instruction`` overrides it). A sample is the observation at step t, the action
chunk a_t .. a_{t+k-1} (padded at the episode end by repeating the last action) and the
instruction. With ``data.forced_skill_chunks = "verified"`` a skill excursion's samples are only
those whose chunk is the skill (``skill_motion.chunks_are_skills``). Images are resized once and
kept as uint8, memory-mapped from a cache beside the file (``FILE.hdf5.cache``,
:mod:`.image_cache`), or held in memory (``image_cache=False``). An episode whose ``dones`` end
in 0 was cut short (``sdp-drake collect --max-seconds``: a start scene), so nothing says the arm
stops after its last action: only its steps with a whole chunk of recorded actions are samples,
never padded ones.

Normalisation: ``minmax`` (default) maps each action / proprio dimension linearly from its
[min, max] over the data to [-1, 1] (matching sigma_data = 0.5: a uniform on [-1, 1] has std
0.58); ``meanstd`` standardises instead. Constant dimensions get a unit range so they map to 0.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

import cv2
import numpy as np
import torch

from sdp_drake.demos import CAMERA_FILE_KEYS, demo_lengths, parts_dir, read_demos
from sdp_drake.skill_motion import chunks_are_skills

from .config import TARGET_SLOTS, PolicyConfig
from .image_cache import cached_frames


def resize_image(image: np.ndarray, size: int) -> np.ndarray:
    """HxWx3 uint8 -> size x size x 3 uint8 (area interpolation when shrinking)."""
    if image.shape[0] == size and image.shape[1] == size:
        return np.ascontiguousarray(image)
    interp = cv2.INTER_AREA if image.shape[0] > size else cv2.INTER_LINEAR
    return cv2.resize(image, (size, size), interpolation=interp)


@dataclass
class Normalizer:
    """Affine per-dimension normalisation: normalised = (x - offset) / scale."""

    offset: np.ndarray
    scale: np.ndarray
    kind: str
    low: np.ndarray
    high: np.ndarray

    @classmethod
    def fit(cls, data: np.ndarray, kind: str) -> "Normalizer":
        data = np.asarray(data, dtype=np.float64).reshape(-1, data.shape[-1])
        low, high = data.min(0), data.max(0)
        if kind == "minmax":
            offset, scale = (high + low) / 2, (high - low) / 2
        elif kind == "meanstd":
            offset, scale = data.mean(0), data.std(0)
        else:
            raise ValueError(f"unknown normalization {kind!r}")
        scale = np.where(scale < 1e-6, 1.0, scale)
        return cls(offset.astype(np.float32), scale.astype(np.float32), kind, low.astype(np.float32), high.astype(np.float32))

    @classmethod
    def concatenated(cls, parts: Sequence["Normalizer"]) -> "Normalizer":
        """The statistics of ``parts``' dimensions side by side (one kind)."""
        cat = lambda k: np.concatenate([getattr(p, k) for p in parts])  # noqa: E731
        return cls(cat("offset"), cat("scale"), parts[0].kind, cat("low"), cat("high"))

    def repeated(self, n: int) -> "Normalizer":
        """The same statistics for ``n`` consecutive copies of the dimensions."""
        return Normalizer(np.tile(self.offset, n), np.tile(self.scale, n), self.kind, np.tile(self.low, n),
                          np.tile(self.high, n))

    def normalize(self, x: np.ndarray) -> np.ndarray:
        return ((x - self.offset) / self.scale).astype(np.float32)

    def unnormalize(self, x: np.ndarray) -> np.ndarray:
        return (x * self.scale + self.offset).astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Normalizer":
        arr = lambda k: np.asarray(d[k], dtype=np.float32)  # noqa: E731
        return cls(arr("offset"), arr("scale"), d["kind"], arr("low"), arr("high"))


@dataclass
class TrainingEpisode:
    """A stored demonstration (``sdp_drake.demos``) as training uses it: images resized, the
    proprioception keys joined, the auxiliary and target columns picked from ``states``."""

    static: np.ndarray  # (T, S, S, 3) uint8, resized
    wrist: np.ndarray
    proprio: np.ndarray  # (T, P) float32, raw
    actions: np.ndarray  # (T, A) float32, raw
    skills: np.ndarray  # (T,) int64, -1 where unknown
    instruction: str
    source: str
    aux: np.ndarray | None = None  # (T, K) float32: the cfg.model.aux_state_columns of `states`
    finished: bool = True  # False: cut short (dones end in 0); chunks must not be padded
    yaw4: np.ndarray | None = None  # (T, 2 blocks) float32: (cos 4 yaw, sin 4 yaw) of cfg.model.target_yaw_columns' blocks
    named_blocks: tuple[str, ...] | None = None  # bodies the instruction names, as recorded (None: not recorded)
    forced: np.ndarray | None = None  # (T,) int64: the skill of an expert's skill excursion, -1 elsewhere


def load_episodes(paths: Sequence[str | Path], cfg: PolicyConfig, image_cache: bool = True) -> list[TrainingEpisode]:
    """Every demo of every file (read by ``sdp_drake.demos.read_demos``), images resized to
    ``cfg.model.image_size``: memory-mapped from each file's cache with ``image_cache`` (built
    on first use), else held in memory."""
    model = cfg.model
    cameras = [CAMERA_FILE_KEYS[c] for c in model.cameras]
    episodes: list[TrainingEpisode] = []
    for path in map(Path, paths):
        frames = None
        if image_cache and path.is_file() and not parts_dir(path).exists():  # a file being written: not cached
            frames = cached_frames(path, cameras, model.image_size, lambda: _resized_frames(path, cameras, model.image_size),
                                   demo_lengths(path))
        for demo in read_demos(path, model.proprio_keys if frames is not None else (*cameras, *model.proprio_keys)):
            where = f"{path}:{demo.key}"
            _check_obs(where, demo.obs_names, (*cameras, *model.proprio_keys))
            if demo.instruction is None:
                raise KeyError(f"{path}: data.attrs has no 'problem_info' with the language instruction")
            actions = np.asarray(demo.datasets["actions"], dtype=np.float32)
            if actions.ndim != 2 or actions.shape[1] != model.action_dim:
                raise ValueError(f"{where}/actions has shape {actions.shape}, expected (T, {model.action_dim})")
            t = actions.shape[0]
            static, wrist = ((frames[demo.key][k] for k in cameras) if frames is not None else
                             (_resized(demo.obs[k], model.image_size) for k in cameras))
            proprio = np.concatenate([demo.obs[k].astype(np.float32).reshape(t, -1) for k in model.proprio_keys], axis=1)
            skills = demo.datasets["skills"].astype(np.int64) if "skills" in demo.datasets else np.full(t, -1, np.int64)
            finished = "dones" not in demo.datasets or bool(demo.datasets["dones"][-1])
            named = tuple(json.loads(demo.attrs["named_blocks"])) if "named_blocks" in demo.attrs else None
            states = demo.datasets.get("states")
            forced = demo.datasets.get("forced_skills")
            episodes.append(TrainingEpisode(static, wrist, proprio, actions, skills, demo.instruction, where,
                                    _state_columns(states, model.aux_state_columns, where), finished,
                                    block_yaw_features(_state_columns(states, model.target_yaw_columns, where)), named,
                                    None if forced is None else forced.astype(np.int64)))
    if not episodes:
        raise ValueError(f"no demonstrations found in {', '.join(map(str, paths))}")
    return episodes


def _resized(images: np.ndarray, size: int) -> np.ndarray:
    return np.stack([resize_image(im, size) for im in images])


def _check_obs(where: str, names: Sequence[str], keys: Sequence[str]) -> None:
    for key in keys:
        if key not in names:
            raise KeyError(f"{where}/obs has no {key!r} (has {sorted(names)})")


def _resized_frames(path: Path, cameras: Sequence[str], size: int) -> Iterator[tuple[str, dict[str, np.ndarray]]]:
    """What the image cache stores: each demo's frames of ``cameras``, resized, in file order."""
    for demo in read_demos(path, cameras):
        _check_obs(f"{path}:{demo.key}", demo.obs_names, cameras)
        yield demo.key, {k: _resized(demo.obs[k], size) for k in cameras}


def _state_columns(states: np.ndarray | None, columns: Sequence[int], where: str) -> np.ndarray | None:
    """The ``columns`` of a demo's ``states`` (T, K) float32, or None when none are asked for."""
    if not columns:
        return None
    if states is None:
        raise KeyError(f"{where} has no 'states' dataset, which aux_state_columns reads")
    states = np.asarray(states, dtype=np.float32)
    if max(columns) >= states.shape[1]:
        raise ValueError(f"{where}/states has {states.shape[1]} columns; aux_state_columns asks for {max(columns)}")
    return states[:, list(columns)]


def block_yaw_features(quaternions: np.ndarray | None) -> np.ndarray | None:
    """(T, 4 n) (qw, qx, qy, qz) per body -> (T, 2 n) (cos 4 yaw, sin 4 yaw) per body, with yaw
    the rotation about world z of the body's x axis (q and -q give the same)."""
    if quaternions is None:
        return None
    w, x, y, z = (quaternions.reshape(len(quaternions), -1, 4)[..., i].astype(np.float64) for i in range(4))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([np.cos(4 * yaw), np.sin(4 * yaw)], axis=-1).reshape(len(quaternions), -1).astype(np.float32)


def named_blocks(instruction: str, colours: Sequence[str]) -> list[int]:
    """Indices into ``colours`` of the blocks an instruction names, in the order it first names
    them ("stack the red block on the blue block" -> red, blue), at most TARGET_SLOTS."""
    words = re.findall(r"[a-z]+", instruction.lower())
    order = sorted((words.index(c), i) for i, c in enumerate(colours) if c in words)
    return [i for _, i in order][:TARGET_SLOTS]


def recorded_named_blocks(bodies: Sequence[str], colours: Sequence[str]) -> list[int]:
    """Indices into ``colours`` of recorded named bodies: a task block's body is named after the
    colour of its model file (red_block), whatever colour a randomised scene painted it."""
    return [colours.index(b.split("_")[0]) for b in bodies][:TARGET_SLOTS]


def instructed_targets(aux: np.ndarray, instruction: str, colours: Sequence[str],
                       yaw4: np.ndarray | None = None,
                       bodies: Sequence[str] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(T, d TARGET_SLOTS) raw targets of the named blocks, zeros in the slots not named, and
    the (d TARGET_SLOTS,) mask of the slots named. ``aux`` holds the (x, y) of every block of
    ``colours``, pair by pair; a slot is its block's (x, y) (d = 2), followed by its (cos 4 yaw,
    sin 4 yaw) from ``yaw4`` (same layout) when given (d = 4). The named blocks are the
    recorded ``bodies`` when given, else the colour words of the instruction."""
    d = 2 if yaw4 is None else 4
    target = np.zeros((len(aux), d * TARGET_SLOTS), dtype=np.float32)
    mask = np.zeros(d * TARGET_SLOTS, dtype=np.float32)
    named = named_blocks(instruction, colours) if bodies is None else recorded_named_blocks(bodies, colours)
    for slot, block in enumerate(named):
        target[:, d * slot : d * slot + 2] = aux[:, 2 * block : 2 * block + 2]
        if yaw4 is not None:
            target[:, d * slot + 2 : d * slot + 4] = yaw4[:, 2 * block : 2 * block + 2]
        mask[d * slot : d * slot + d] = 1.0
    return target, mask


def fit_normalizers(episodes: Sequence[TrainingEpisode], kind: str, target_slots: int = 0) -> dict[str, Normalizer]:
    """Statistics of actions and proprioception, and of the auxiliary targets if loaded. With
    ``target_slots``, also the instructed target's: one (x, y) normaliser fitted over every
    block's positions (the aux columns, pair by pair), followed, when the episodes carry
    ``yaw4``, by one fitted over every block's (cos 4 yaw, sin 4 yaw), repeated for each slot."""
    out = {
        "actions": Normalizer.fit(np.concatenate([e.actions for e in episodes]), kind),
        "proprio": Normalizer.fit(np.concatenate([e.proprio for e in episodes]), kind),
    }
    if episodes[0].aux is not None:
        aux = np.concatenate([e.aux for e in episodes])
        out["aux"] = Normalizer.fit(aux, kind)
        if target_slots:
            slot = [Normalizer.fit(aux.reshape(-1, 2), kind)]
            if episodes[0].yaw4 is not None:
                slot.append(Normalizer.fit(np.concatenate([e.yaw4 for e in episodes]).reshape(-1, 2), kind))
            out["target"] = Normalizer.concatenated(slot).repeated(target_slots)
    return out


class DemoDataset:
    """All (episode, t) samples; :meth:`batch` gathers a batch of normalised tensors."""

    def __init__(self, episodes: list[TrainingEpisode], cfg: PolicyConfig, normalizers: dict[str, Normalizer] | None = None):
        self.cfg = cfg
        self.episodes = episodes
        slots = TARGET_SLOTS if cfg.model.target_blocks else 0
        self.normalizers = dict(normalizers or fit_normalizers(episodes, cfg.data.normalization, slots))
        needed = {"aux": episodes[0].aux is not None, "target": bool(slots)}
        sizes = {"target": cfg.model.target_slot_dims * slots}
        missing = [k for k, need in needed.items() if need and (
            k not in self.normalizers or len(self.normalizers[k].offset) != sizes.get(k, len(self.normalizers[k].offset)))]
        if missing:  # e.g. a warm restart (--init) from a run without these targets (or without their yaw)
            fitted = fit_normalizers(episodes, cfg.data.normalization, slots)
            self.normalizers.update({k: fitted[k] for k in missing})
        ticks = [self._sample_ticks(ep) for ep in episodes]
        self.left_out = sum(self._sample_steps(ep) - len(t) for ep, t in zip(episodes, ticks))  # excursion samples
        self.index = np.array([(e, t) for e, ts in enumerate(ticks) for t in ts], dtype=np.int64).reshape(-1, 2)
        if not len(self.index):
            raise ValueError(f"no samples: every episode was cut short before one whole chunk of {cfg.model.chunk_size} actions")
        self._actions = [self.normalizers["actions"].normalize(e.actions) for e in episodes]
        self._proprio = [self.normalizers["proprio"].normalize(e.proprio) for e in episodes]
        self._aux = [self.normalizers["aux"].normalize(e.aux) for e in episodes] if episodes[0].aux is not None else None
        self._target: list[tuple[np.ndarray, np.ndarray]] | None = None
        if slots:
            self._target = []
            for e in episodes:
                assert e.aux is not None  # validate(): target_blocks needs aux_state_columns
                target, mask = instructed_targets(e.aux, e.instruction, cfg.model.target_blocks, e.yaw4, e.named_blocks)
                self._target.append((self.normalizers["target"].normalize(target) * mask, mask))
        self.instructions = sorted({e.instruction for e in episodes})

    def _sample_steps(self, episode: TrainingEpisode) -> int:
        """How many of the episode's first steps are samples (all, unless it was cut short)."""
        steps = len(episode.actions)
        return steps if episode.finished else max(0, steps - self.cfg.model.chunk_size + 1)

    def _sample_ticks(self, episode: TrainingEpisode) -> np.ndarray:
        """The episode's sample ticks: its first _sample_steps, less the excursion samples whose
        chunk is not their skill where data.forced_skill_chunks is "verified"."""
        ticks = np.arange(self._sample_steps(episode))
        if self.cfg.data.forced_skill_chunks == "all" or episode.forced is None:
            return ticks
        forced = episode.forced[ticks]
        keep = (forced < 0) | chunks_are_skills(episode.actions, episode.forced, self.cfg.model.chunk_size)[ticks]
        return ticks[keep]

    @classmethod
    def from_files(cls, paths: Sequence[str | Path], cfg: PolicyConfig, normalizers: dict[str, Normalizer] | None = None):
        return cls(load_episodes(paths, cfg), cfg, normalizers)

    @property
    def proprio_dim(self) -> int:
        return int(self._proprio[0].shape[1])

    def __len__(self) -> int:
        return len(self.index)

    def start_indices(self, ticks: int) -> np.ndarray:
        """The indices of the samples in each episode's first ``ticks`` ticks."""
        return np.flatnonzero(self.index[:, 1] < ticks)

    def start_weights(self, weight: float) -> torch.Tensor:
        """Per-sample sampling weights: ``weight`` for the samples of an episode's first
        ``chunk_size`` ticks (``DataConfig.start_weight``), 1 for the others."""
        weights = np.ones(len(self.index))
        weights[self.start_indices(self.cfg.model.chunk_size)] = weight
        return torch.from_numpy(weights)

    def chunk(self, e: int, t: int) -> np.ndarray:
        """Normalised actions a_t .. a_{t+k-1}, the last action repeated past the end."""
        acts = self._actions[e]
        idx = np.minimum(np.arange(t, t + self.cfg.model.chunk_size), len(acts) - 1)
        return acts[idx]

    def batch(self, indices: Sequence[int]) -> dict[str, Any]:
        rows = self.index[np.asarray(indices, dtype=np.int64)]
        eps = [self.episodes[e] for e, _ in rows]
        out = {
            "static": torch.from_numpy(np.stack([ep.static[t] for ep, (_, t) in zip(eps, rows)])).permute(0, 3, 1, 2),
            "wrist": torch.from_numpy(np.stack([ep.wrist[t] for ep, (_, t) in zip(eps, rows)])).permute(0, 3, 1, 2),
            "proprio": torch.from_numpy(np.stack([self._proprio[e][t] for e, t in rows])),
            "actions": torch.from_numpy(np.stack([self.chunk(e, t) for e, t in rows])),
            "skills": torch.from_numpy(np.array([ep.skills[t] for ep, (_, t) in zip(eps, rows)], dtype=np.int64)),
            "instruction": [ep.instruction for ep in eps],
        }
        forced = np.array([-1 if ep.forced is None else ep.forced[t] for ep, (_, t) in zip(eps, rows)], dtype=np.int64)
        if (forced >= 0).any():
            # an excursion's skill was chosen from outside, not by what the robot sees: the denoiser
            # is conditioned on it, and the router is not taught to predict it
            out["forced_skill"] = torch.from_numpy(forced)
            out["skills"][forced >= 0] = -1
        if self._aux is not None:
            out["aux"] = torch.from_numpy(np.stack([self._aux[e][t] for e, t in rows]))
        if self._target is not None:
            out["target"] = torch.from_numpy(np.stack([self._target[e][0][t] for e, t in rows]))
            out["target_mask"] = torch.from_numpy(np.stack([self._target[e][1] for e, _ in rows]))
        return out


def augment_images(images: torch.Tensor, shift: int, color: float, generator: torch.Generator) -> torch.Tensor:
    """Random shift (replicate-pad by ``shift`` then random crop) and brightness/contrast
    jitter of strength ``color``; (B, 3, H, W) uint8 in, float in [0, 255] out."""
    x = images.float()
    b, _, h, w = x.shape
    if shift > 0:
        padded = torch.nn.functional.pad(x, (shift,) * 4, mode="replicate")
        ox = torch.randint(0, 2 * shift + 1, (b,), generator=generator)
        oy = torch.randint(0, 2 * shift + 1, (b,), generator=generator)
        x = torch.stack([padded[i, :, oy[i] : oy[i] + h, ox[i] : ox[i] + w] for i in range(b)])
    if color > 0:
        bright = 1 + (torch.rand(b, 1, 1, 1, generator=generator) * 2 - 1) * color
        contrast = 1 + (torch.rand(b, 1, 1, 1, generator=generator) * 2 - 1) * color
        mean = x.mean(dim=(1, 2, 3), keepdim=True)
        x = ((x - mean) * contrast + mean) * bright
        x = x.clamp(0, 255)
    return x


def jitter_proprio(proprio: torch.Tensor, std: float, generator: torch.Generator) -> torch.Tensor:
    """Normalised proprioception (B, D) plus Gaussian noise of standard deviation ``std``
    (``DataConfig.aug_proprio``: it keeps the policy from extrapolating the arm's position
    instead of looking at the images)."""
    if std <= 0:
        return proprio
    return proprio + std * torch.randn(proprio.shape, generator=generator)
