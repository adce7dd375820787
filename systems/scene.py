"""Scenes and episodes: which objects play which part, a task instance from a seed, the
evaluation's scene variants (unseen objects, distractors, a moved camera, held-out phrasings) and
collection's randomised scenes. Collection, evaluation, chains, steering, skill plans,
diagnostics and the gym environment all set their episodes up here.

Episode ``i`` of a run seeded ``s`` has the instance seed :func:`episode_seed` ``(s, i)``, in
collection and evaluation alike.

Randomised training scenes: block colours, distractors, camera pose, light, table colour and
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
import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml
from pydrake.math import RigidTransform, RotationMatrix

from sdp_drake.data_recipe import SceneRandomization
from sdp_drake.models import MODELS_DIR
from sdp_drake.systems.scenario import (
    CameraConfig,
    ObjectConfig,
    Pose,
    Scenario,
    load_scenario,
    scenario_fingerprint,
    scenario_with,
)
from sdp_drake.systems.tasks import (
    BLOCK_SIZE,
    SuccessSpec,
    TaskInstance,
    TaskSpec,
    colour_of,
    load_task,
    load_task_file,
    match_instruction,
    match_instruction_by_meaning,
    sample_instance,
)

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

GENERALIZATIONS: dict[str, str | None] = {
    "none": None,
    "unseen": str(MODELS_DIR / "scenarios" / "unseen_object.yaml"),
    "unseen_shape": str(MODELS_DIR / "scenarios" / "unseen_shape.yaml"),
    "distractors": str(MODELS_DIR / "scenarios" / "distractors.yaml"),
    "camera": str(MODELS_DIR / "scenarios" / "moved_camera.yaml"),
    "phrasing": None,  # the default scene, instructions from HELD_OUT_PHRASINGS
}
# generalization -> the phrasing bank its instructions are drawn from instead of the tasks' own
HELD_OUT_PHRASINGS: dict[str, str] = {"phrasing": str(HELD_OUT_PHRASINGS_FILE)}
# Distractors: sampled in this table region (x0, x1, y0, y1), this far from blocks and each other.
# The table ends at x = 0.6 (a 1.2 m square about the arm's base): x1 = 0.55 keeps the longest
# distractor, the 8 cm bar at any yaw, on it (up to 0.66 put a third of them off the edge).
DISTRACTOR_REGION = (0.26, 0.55, -0.17, 0.19)
DISTRACTOR_SPACING = 0.09
REST_Z = {"orange_cylinder": 0.025 + 1e-4}  # resting height of an object's frame; blocks: half their side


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


def episode_seed(seed: int, index: int) -> int:
    """The simulation seed of attempt ``index`` of a run seeded ``seed`` (a 32-bit int).

    Hashing (seed, index) through SeedSequence keeps runs with nearby seeds from sharing
    episodes, which ``seed + index`` would do.
    """
    if seed < 0 or index < 0:
        raise ValueError(f"seed and index must be non-negative, got seed={seed}, index={index}")
    return int(np.random.SeedSequence([seed, index]).generate_state(1, dtype=np.uint32)[0])


def station_fingerprint(scenario: str | Path | None) -> str:
    """:func:`~sdp_drake.systems.scenario.scenario_fingerprint` of the station collection
    builds from ``scenario`` (None: the default scene); a recipe refuses a finished file whose
    station differs (a camera moved, an object changed)."""
    return scenario_fingerprint(load_scenario(scenario) if scenario else load_scenario())


def run_scenario(path: str | None, execute_steps: int | None):
    """The scenario episodes run in: ``path`` (None: the default) with ``execute_steps`` set
    when given (out of range: a ScenarioError)."""
    scenario = load_scenario(path) if path else load_scenario()
    return scenario_with(scenario, execute_steps=execute_steps) if execute_steps is not None else scenario


@dataclass(frozen=True)
class Scene:
    """Which free objects of a scenario play which part.

    ``blocks``: the objects tasks draw their roles from (tasks.yaml's blocks present in the
    scenario, then novel objects standing in for the missing ones); ``unseen``: those novel
    stand-ins (the first becomes the task's ``block``); ``distractors``: novel objects beyond
    that, placed at random at every reset and used by no task.
    """

    blocks: tuple[str, ...]
    unseen: tuple[str, ...] = ()
    distractors: tuple[str, ...] = ()
    phrasings: str | None = None  # a phrasing bank (YAML) the instructions come from instead of the task's


def scene_of(scenario, phrasings: str | None = None) -> Scene:
    known_blocks = load_task_file().blocks
    free = [o.name for o in scenario.objects if not o.fixed]
    known = [b for b in known_blocks if b in free]
    novel = [n for n in free if n not in known_blocks]
    missing = len(known_blocks) - len(known)
    return Scene(tuple(known + novel[:missing]), tuple(novel[:missing]), tuple(novel[missing:]), phrasings)


def _swap_colours(text: str, a: str, b: str) -> str:
    ca, cb = colour_of(a), colour_of(b)
    return re.sub(rf"\b({re.escape(ca)}|{re.escape(cb)})\b", lambda m: cb if m.group(1) == ca else ca, text)


def _shape_named(text: str, name: str) -> str:
    """``text`` calling object ``name`` by its shape where the task's phrasing says block: the
    name's colour then shape (orange_cylinder: "orange block" -> "orange cylinder")."""
    colour, _, shape = name.partition("_")
    return re.sub(rf"\b{re.escape(colour)} block\b", f"{colour} {shape}", text) if shape and shape != "block" else text


def _resting(poses: dict, name: str) -> dict:
    """``poses`` with object ``name``'s raised to where it rests on the table, if it is not a
    block (REST_Z): instances are sampled for blocks."""
    if name not in REST_Z or name not in poses:
        return poses
    xyz = poses[name].translation().copy()
    xyz[2] = REST_Z[name]
    return {**poses, name: RigidTransform(poses[name].rotation(), xyz)}


def place_distractors(inst, names: Sequence[str], seed: int, keep_clear: Sequence[tuple[float, float, float]] = (),
                      rest_z: dict[str, float] | None = None) -> dict:
    """Random poses for ``names``, away from every block of ``inst``, from a pushed block's path
    and from the discs ``keep_clear`` ((x, y, radius): fixed objects); each at its ``rest_z``
    height (default: REST_Z's, else a block's)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0xD15]))
    x0, x1, y0, y1 = DISTRACTOR_REGION
    taken = [X.translation()[:2] for X in inst.block_poses.values()]
    pushed = inst.roles.get("block") if inst.spec.success.predicate == "pushed" else None
    lane = inst.block_poses[pushed].translation()[:2] if pushed else None
    out = {}
    for name in names:
        for _ in range(2000):
            p = rng.uniform([x0, y0], [x1, y1])
            if taken and min(np.linalg.norm(p - q) for q in taken) < DISTRACTOR_SPACING:
                continue
            if lane is not None and abs(p[0] - lane[0]) < 0.08 and abs(p[1] - lane[1]) < 0.22:
                continue
            if any(math.hypot(p[0] - cx, p[1] - cy) < r for cx, cy, r in keep_clear):
                continue
            break
        else:
            raise RuntimeError(f"no room for distractor {name!r} on the table")
        taken.append(p)
        z = (rest_z or REST_Z).get(name, BLOCK_SIZE / 2 + 1e-4)
        out[name] = RigidTransform(RotationMatrix.MakeZRotation(rng.uniform(-math.pi, math.pi)), [p[0], p[1], z])
    return out


def make_instance(spec, seed: int, scene: Scene):
    """The task instance of ``seed`` in ``scene``: roles drawn from the scene's blocks, the unseen
    object (if any) as the task's block, distractors placed, the instruction from the scene's
    phrasing bank if it has one (the same roles and layout as without)."""
    templates = phrasing_bank(scene.phrasings)[spec.name] if scene.phrasings else None
    inst = sample_instance(spec, seed, list(scene.blocks), templates=templates)
    if scene.unseen and "block" in inst.roles and inst.roles["block"] != scene.unseen[0]:
        u, old = scene.unseen[0], inst.roles["block"]
        roles = {r: (u if o == old else old if o == u else o) for r, o in inst.roles.items()}
        poses = dict(inst.block_poses)
        poses[u], poses[old] = inst.block_poses[old], inst.block_poses[u]
        inst = replace(inst, roles=roles, block_poses=poses, instruction=_swap_colours(inst.instruction, old, u))
    if scene.unseen:
        u = scene.unseen[0]
        inst = replace(inst, block_poses=_resting(inst.block_poses, u), instruction=_shape_named(inst.instruction, u))
    if scene.distractors:
        inst = replace(inst, block_poses={**inst.block_poses, **place_distractors(inst, scene.distractors, seed)})
    return inst


def instruction_task(instruction: str):
    """What ``sdp-drake sim`` makes of an instruction: ``(matched, closest)``. ``matched`` is
    the task, roles and choices of one of the tasks' phrasings
    (:func:`~sdp_drake.systems.tasks.match_instruction`), else those of the task closest in
    meaning when it is close (:func:`~sdp_drake.systems.tasks.match_instruction_by_meaning`),
    else None; ``closest`` is that meaning match (None when a phrasing matched)."""
    exact = match_instruction(instruction)
    if exact is not None:
        return exact, None
    closest = match_instruction_by_meaning(instruction)
    if closest is None or not closest.close:
        return None, closest
    return (closest.spec, closest.roles, closest.choices), closest


def main_job_instance(instruction: str, seed: int, time_limit: float | None = None, task=None):
    """The task instance ``sdp-drake sim --instruction I --seed S`` runs, and the task, roles
    and choices :func:`instruction_task` made of I (``task``, when given, is its result; None:
    no task is close; then a task of its own with no success check, ``time_limit`` or 30 s long)."""
    matched, _ = instruction_task(instruction) if task is None else task
    if matched is None:
        spec = TaskSpec(name="free", instructions=[instruction], success=SuccessSpec("never", {}),
                        time_limit=time_limit or 30.0)
        return sample_instance(spec, seed, instruction=instruction), None
    spec, roles, choices = matched
    return sample_instance(spec, seed, roles=roles, choices=choices, instruction=instruction), matched


def random_scene(task: str, seed: int, base: Scenario, options: SceneRandomization) -> RandomScene:
    """Episode ``seed``'s randomised draw for ``task`` from ``base``: what collection builds and
    ``sdp-drake render`` checks a state file's scene against."""
    return randomize_scene(base, list(load_task_file().blocks), task, load_task(task).instructions, options, seed)


def randomized_instance(task: str, seed: int, base: Scenario, options: SceneRandomization,
                        block_region: list[float] | None = None) -> tuple[RandomScene, TaskInstance]:
    """Episode ``seed``'s randomised scene drawn from ``base`` under ``options`` (collection's
    ``randomize``), and its task instance there: the colours drawn named, the phrasings drawn
    from, the distractors placed."""
    spec = load_task(task)
    scene = random_scene(task, seed, base, options)
    instance = sample_instance(spec, seed, block_region=block_region, colour_words=scene.colour_words,
                               templates=scene.templates)
    if scene.distractors:
        heights = {name: z + 1e-4 for name, z in DISTRACTOR_SHAPES.items()}
        clear = [(*o.pose.xyz[:2], DISTRACTOR_KEEP_CLEAR[o.name]) for o in scene.scenario.objects
                 if o.name in DISTRACTOR_KEEP_CLEAR]
        poses = place_distractors(instance, scene.distractors, seed, keep_clear=clear, rest_z=heights)
        instance = replace(instance, block_poses={**instance.block_poses, **poses})
    return scene, instance
