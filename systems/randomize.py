"""Randomised training scenes: block colours, distractors, camera pose, light, table colour and
phrasings, drawn per episode from its seed.

A policy trained on one look of the world fails on another (an unseen colour, distractors, a
moved camera). Collection with ``randomize`` draws, per episode and seeded:

- ``colours``: each task block a distinct colour of :data:`TRAINING_PALETTE`, the instruction
  naming the colour drawn. Purple and orange are left out: they are the evaluation's unseen
  colours (``--generalization unseen`` / ``distractors``).
- ``distractors``: that many objects of :data:`DISTRACTOR_SHAPES` (no two alike) in palette
  colours no block has, placed as the evaluation places its distractors.
- ``camera_jitter_m`` / ``camera_jitter_deg``: the static camera moved by up to that much per
  axis and its view turned by up to that angle.
- ``lighting``: the headlight's intensity and tint, and the table's colour.
- ``phrasings``: the instruction drawn from tasks.yaml's templates and the training bank
  (models/tasks/phrasings.yaml) together.

The draws use their own random stream, so the task instance (roles, layout) of a seed is the
one the plain scene has.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import yaml

from sdp_drake.data_recipe import SceneRandomization
from sdp_drake.models import MODELS_DIR
from sdp_drake.systems.scenario import CameraConfig, ObjectConfig, Pose, Scenario, scenario_with

# colour word -> RGB. The first four are the evaluation blocks' own colours (their SDF files).
TRAINING_PALETTE: dict[str, tuple[float, float, float]] = {
    "red": (0.85, 0.1, 0.1), "green": (0.1, 0.7, 0.2), "blue": (0.1, 0.25, 0.9), "yellow": (0.95, 0.85, 0.1),
    "pink": (0.95, 0.45, 0.7), "cyan": (0.1, 0.8, 0.85), "white": (0.93, 0.93, 0.93), "black": (0.08, 0.08, 0.08),
}
HELD_OUT_COLOURS: tuple[str, ...] = ("purple", "orange")  # the evaluation's unseen object and distractors
# model name -> resting height of its frame above the table (m)
DISTRACTOR_SHAPES: dict[str, float] = {"distractor_cylinder": 0.03, "distractor_disc": 0.006,
                                       "distractor_bar": 0.0125, "distractor_cube": 0.015}
# fixed object -> how far from its centre distractors stay (m): the plate's radius and a distractor's reach
DISTRACTOR_KEEP_CLEAR: dict[str, float] = {"plate": 0.08 + 0.045}
TABLE_COLOURS: tuple[tuple[float, float, float], ...] = (
    (0.78, 0.66, 0.5), (0.6, 0.6, 0.62), (0.45, 0.32, 0.22), (0.85, 0.85, 0.8), (0.55, 0.62, 0.5))
PHRASINGS_FILE = MODELS_DIR / "tasks" / "phrasings.yaml"
HELD_OUT_PHRASINGS_FILE = MODELS_DIR / "tasks" / "phrasings_heldout.yaml"
_STREAM = 0x5CE7E  # the randomisation's own random stream, beside the task instance's


@dataclass(frozen=True)
class RandomScene:
    """One episode's draw: the scenario to build, each block's colour word, the distractors and
    the instruction templates to draw from (None: the task's own)."""

    scenario: Scenario
    colour_words: dict[str, str]
    distractors: tuple[str, ...]
    templates: tuple[str, ...] | None


@lru_cache(maxsize=2)
def phrasing_bank(path: str = str(PHRASINGS_FILE)) -> dict[str, tuple[str, ...]]:
    """task -> its phrasings in a bank file (the training bank by default)."""
    raw = yaml.safe_load(open(path))
    return {task: tuple(templates) for task, templates in raw.items()}


def randomize_scene(base: Scenario, blocks: list[str], task: str, task_templates: list[str],
                    options: SceneRandomization, seed: int) -> RandomScene:
    """The scenario and words of episode ``seed`` under ``options``, from ``base`` whose task
    blocks are ``blocks`` (tasks.yaml's order)."""
    from sdp_drake.systems.tasks import colour_of

    if options.distractors > len(DISTRACTOR_SHAPES):
        raise ValueError(f"distractors must be at most {len(DISTRACTOR_SHAPES)}, got {options.distractors}")
    rng = np.random.default_rng(np.random.SeedSequence([seed, _STREAM]))
    colour_words = {b: colour_of(b) for b in blocks}
    objects = list(base.objects)
    if options.colours:
        words = list(TRAINING_PALETTE)
        drawn = [words[i] for i in rng.choice(len(words), size=len(blocks), replace=False)]
        colour_words = dict(zip(blocks, drawn))
        objects = [dataclasses.replace(o, rgba=list(TRAINING_PALETTE[colour_words[o.name]]))
                   if o.name in colour_words else o for o in objects]
    distractors: tuple[str, ...] = ()
    if options.distractors:
        shapes = list(DISTRACTOR_SHAPES)
        distractors = tuple(shapes[i] for i in sorted(rng.choice(len(shapes), options.distractors, replace=False)))
        free = [w for w in TRAINING_PALETTE if w not in colour_words.values()]
        for name in distractors:
            rgb = TRAINING_PALETTE[free[rng.integers(len(free))]]
            objects.append(ObjectConfig(name=name, file=f"package://sdp_drake_models/objects/{name}.sdf",
                                        pose=Pose(xyz=[0.3, 0.0, DISTRACTOR_SHAPES[name]]), rgba=list(rgb)))
    cameras = [_jittered(c, rng, options) if c.name == "static" else c for c in base.cameras]
    changes: dict = {"objects": objects, "cameras": cameras}
    if options.lighting:
        changes["light_intensity"] = float(rng.uniform(0.6, 1.3))
        changes["light_rgb"] = [float(v) for v in rng.uniform(0.85, 1.0, size=3)]
        changes["table_rgba"] = list(TABLE_COLOURS[rng.integers(len(TABLE_COLOURS))])
    templates = (*task_templates, *phrasing_bank().get(task, ())) if options.phrasings else None
    return RandomScene(scenario_with(base, **changes), colour_words, distractors, templates)


def _jittered(cam: CameraConfig, rng: np.random.Generator, options: SceneRandomization) -> CameraConfig:
    """``cam`` moved by up to camera_jitter_m per axis, its view turned by up to camera_jitter_deg."""
    if not (options.camera_jitter_m or options.camera_jitter_deg):
        return cam
    xyz = np.asarray(cam.pose.xyz, float) + rng.uniform(-1, 1, 3) * options.camera_jitter_m
    turn = math.radians(options.camera_jitter_deg)
    if cam.pose.look_at is not None:
        target = np.asarray(cam.pose.look_at, float)
        # a target moved sideways by d at distance L turns the view by atan(d / L)
        reach = np.linalg.norm(target - np.asarray(cam.pose.xyz, float)) * math.tan(turn)
        pose = Pose(xyz=list(xyz), look_at=list(target + rng.uniform(-1, 1, 3) * reach / math.sqrt(3)))
    else:
        pose = Pose(xyz=list(xyz), rpy_deg=list(np.asarray(cam.pose.rpy_deg) + rng.uniform(-1, 1, 3) * options.camera_jitter_deg))
    return dataclasses.replace(cam, pose=pose)
