"""Tasks declared as data (``models/tasks/tasks.yaml``): roles, instructions, the drawer's
initial opening, a success predicate of the plant state, and the expert's plan.

A :class:`TaskInstance` is one randomised episode setup: which block plays which role, the
drawn choices, the instruction, and the initial poses. :func:`set_initial_state` writes it
into a plant context; :func:`check_success` evaluates the task's predicate.
"""


import itertools
import math
import re
import zlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Callable

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context

from sdp_drake.models import MODELS_DIR
from sdp_drake.systems.arm import ARM_JOINTS, FINGER_JOINTS

TASKS_FILE: Path = MODELS_DIR / "tasks" / "tasks.yaml"
BLOCK_SIZE = 0.045
BIN_INNER_HALF = 0.09
BLOCK_SPACING = 0.09


@dataclass
class SuccessSpec:
    predicate: str = ""
    params: dict[str, float] = field(default_factory=dict)


@dataclass
class TaskSpec:
    name: str = ""
    instructions: list[str] = field(default_factory=list)
    roles: list[str] = field(default_factory=list)
    choices: dict[str, list[str]] = field(default_factory=dict)
    drawer: list[float] = field(default_factory=lambda: [0.0, 0.0])
    success: SuccessSpec = field(default_factory=SuccessSpec)
    expert: str = ""
    time_limit: float = 30.0
    long_horizon: bool = False


@dataclass
class TaskFile:
    block_region: list[float] = field(default_factory=lambda: [0.36, 0.56, -0.13, 0.15])
    blocks: list[str] = field(default_factory=list)
    tasks: list[TaskSpec] = field(default_factory=list)


@dataclass
class TaskInstance:
    """One randomised setup of a task."""

    spec: TaskSpec
    roles: dict[str, str]            # role -> object (model instance) name
    choices: dict[str, str]
    instruction: str
    block_poses: dict[str, RigidTransform]
    drawer_opening: float
    seed: int


@lru_cache(maxsize=4)
def load_task_file(path: str = str(TASKS_FILE)) -> TaskFile:
    try:
        data = yaml_load_typed(schema=TaskFile, filename=path)
    except RuntimeError as exc:
        raise ValueError(f"{path}: {str(exc).splitlines()[0]}") from None
    for spec in data.tasks:
        if spec.success.predicate not in PREDICATES:
            raise ValueError(f"{path}: task {spec.name!r} uses unknown predicate {spec.success.predicate!r}; "
                             f"known: {sorted(PREDICATES)}")
        if not spec.instructions:
            raise ValueError(f"{path}: task {spec.name!r} has no instructions")
    return data


def task_names() -> list[str]:
    return [t.name for t in load_task_file().tasks]


def load_task(name: str) -> TaskSpec:
    """The task called ``name``; a ``KeyError`` that lists the known tasks otherwise."""
    for spec in load_task_file().tasks:
        if spec.name == name:
            return spec
    raise KeyError(f"unknown task {name!r}; known tasks: {', '.join(task_names())}")


def colour_of(object_name: str) -> str:
    return object_name.split("_")[0]


def match_instruction(text: str, blocks: list[str] | None = None) -> tuple[TaskSpec, dict[str, str], dict[str, str]] | None:
    """The task, roles and choices of an instruction that one of the tasks' phrasings produces
    (case and a final full stop ignored); None for an instruction outside them."""

    tf = load_task_file()
    blocks = list(tf.blocks if blocks is None else blocks)
    colours = {colour_of(b): b for b in blocks}
    said = text.strip().rstrip(".").lower()
    for spec in tf.tasks:
        for template in spec.instructions:
            pattern = re.escape(template.lower())
            for role in spec.roles:
                pattern = pattern.replace(re.escape("{" + role + "}"), f"(?P<{role}>{'|'.join(colours)})")
            for key, options in spec.choices.items():
                pattern = pattern.replace(re.escape("{" + key + "}"), f"(?P<{key}>{'|'.join(options)})")
            m = re.fullmatch(pattern, said)
            if m is None:
                continue
            roles = {r: colours[m.group(r)] for r in spec.roles}
            if len(set(roles.values())) == len(roles):
                return spec, roles, {k: m.group(k) for k in spec.choices}
    return None


# Cosine similarity (all-MiniLM-L6-v2 sentence embeddings; a task's score is the mean over its
# phrasings with the sentence's colour words filled in) from which an instruction outside the
# phrasings counts as that task. Measured on 30 paraphrases of the nine tasks ("put the red cube
# in the bin", "shut the drawer", ...) and 30 unrelated sentences ("what is the weather", "paint
# the wall blue", ...): paraphrases 0.559 ("pick the green cube up") to 0.97, each matched to its
# own task; unrelated -0.02 to 0.540 ("paint the wall blue"; next "wear the blue shirt" 0.489).
# 0.55 lies in the gap; the margin is small, so the match and its similarity are printed.
MEANING_THRESHOLD = 0.55


@dataclass
class MeaningMatch:
    """The task closest in meaning to an instruction, its roles bound from the colour words."""

    spec: TaskSpec
    roles: dict[str, str]
    choices: dict[str, str]
    similarity: float        # mean cosine similarity to the task's phrasings
    phrasing: str            # the closest phrasing, filled in

    @property
    def close(self) -> bool:
        return self.similarity >= MEANING_THRESHOLD


def match_instruction_by_meaning(text: str, blocks: list[str] | None = None,
                                 encoder: str = "minilm") -> MeaningMatch | None:
    """The task an instruction outside the phrasings means (:class:`MeaningMatch`; check its
    ``close`` before trusting it), or None when the instruction names too few colours for any
    task (every task without roles is always a candidate, so this is rare).

    The colour words said, in order, bind a task's roles in the order the task declares them
    (``stack_blocks``: block, then base); a task needing more distinct colours than were said is
    left out. A choice word said (``left``) fixes that choice; otherwise each option is tried.
    Every (task, roles, choices) is scored by the mean cosine similarity, under the frozen
    ``encoder`` (sdp_drake.policy.text), between the instruction and the task's phrasings filled
    with them; the best is returned."""
    # lazy: keeps torch out of processes that load no model (collection and render workers)
    from sdp_drake.policy.text import load_text_encoder

    tf = load_task_file()
    colours = {colour_of(b): b for b in (tf.blocks if blocks is None else blocks)}
    words = re.findall(r"[a-z]+", text.lower())
    said = list(dict.fromkeys(w for w in words if w in colours))
    options: list[tuple[TaskSpec, dict[str, str], dict[str, str], list[str]]] = []
    for spec in tf.tasks:
        if len(said) < len(spec.roles):
            continue
        roles = dict(zip(spec.roles, said))
        fixed = {k: [o for o in v if o in words] or list(v) for k, v in sorted(spec.choices.items())}
        for combo in itertools.product(*fixed.values()):
            choices = dict(zip(fixed, combo))
            options.append((spec, roles, choices, [t.format(**roles, **choices) for t in spec.instructions]))
    if not options:
        return None
    phrasings = [p for *_, ps in options for p in ps]
    emb = load_text_encoder(encoder).sentence_embeddings([text, *phrasings])
    sims = (emb[1:] @ emb[0]).tolist()
    best, start = None, 0
    for spec, roles, choices, ps in options:
        own = sims[start:start + len(ps)]
        start += len(ps)
        score = sum(own) / len(own)
        if best is None or score > best.similarity:
            best = MeaningMatch(spec, {r: colours[c] for r, c in roles.items()}, choices, score,
                                ps[max(range(len(ps)), key=own.__getitem__)])
    return best


def task_rng(seed: int, task: str, stream: int) -> np.random.Generator:
    """A random stream of an instance seed and its task's name: the protocol's tasks share their
    instance seeds, so a draw keyed by the seed alone would fall alike in every task."""
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(task.encode()), stream]))


def sample_instance(spec: TaskSpec, seed: int, blocks: list[str] | None = None,
                    roles: dict[str, str] | None = None, choices: dict[str, str] | None = None,
                    instruction: str | None = None, block_region: list[float] | None = None,
                    colour_words: dict[str, str] | None = None,
                    templates: tuple[str, ...] | None = None) -> TaskInstance:
    """Draw roles, choices, the instruction and a collision-free block layout from ``seed``.

    ``roles``, ``choices`` and ``instruction``, when given, are kept as they are (an instruction
    typed by a user, parsed by :func:`match_instruction`); the rest is drawn. ``block_region``
    ([x_min, x_max, y_min, y_max]) replaces the task file's region, for collecting
    demonstrations over a wider area than the evaluation draws from. ``colour_words`` (block ->
    the word the instruction uses; default its name's colour) and ``templates`` (drawn from
    instead of the task's phrasings, by a stream of their own so that the layout stays the
    seed's) serve randomised scenes (systems/scene.py)."""
    tf = load_task_file()
    blocks = list(tf.blocks if blocks is None else blocks)
    rng = np.random.default_rng(seed)
    if len(spec.roles) > len(blocks):
        raise ValueError(f"task {spec.name!r} needs {len(spec.roles)} blocks, the scene has {len(blocks)}")
    chosen = rng.choice(len(blocks), size=len(spec.roles), replace=False)
    drawn_roles = {role: blocks[i] for role, i in zip(spec.roles, chosen)}
    drawn_choices = {k: str(v[rng.integers(len(v))]) for k, v in sorted(spec.choices.items())}
    template = spec.instructions[rng.integers(len(spec.instructions))]
    roles = drawn_roles if roles is None else dict(roles)
    choices = drawn_choices if choices is None else dict(choices)
    if templates is not None:
        pick = np.random.default_rng(np.random.SeedSequence([seed, 0x7E47]))
        template = templates[pick.integers(len(templates))]
    words = colour_words or {}
    if instruction is None:
        instruction = template.format(**{r: words.get(o, colour_of(o)) for r, o in roles.items()}, **choices)
    region = tf.block_region if block_region is None else list(block_region)
    poses = _sample_layout(rng, blocks, region, roles, choices, spec)
    lo, hi = spec.drawer
    opening = float(rng.uniform(lo, hi)) if hi > lo else float(lo)
    return TaskInstance(spec, roles, choices, instruction, poses, opening, seed)


def _sample_layout(rng: np.random.Generator, blocks: list[str], region: list[float], roles: dict[str, str],
                   choices: dict[str, str], spec: TaskSpec) -> dict[str, RigidTransform]:
    x0, x1, y0, y1 = region
    pushed = roles.get("block") if spec.success.predicate == "pushed" else None
    for _attempt in range(1000):
        xy: dict[str, np.ndarray] = {}
        for name in blocks:
            lo_y, hi_y = y0, y1
            if name == pushed:  # leave room to push it 10 cm without leaving the region
                lo_y, hi_y = (y0, y1 - 0.10) if choices.get("side") == "left" else (y0 + 0.10, y1)
            xy[name] = rng.uniform([x0, lo_y], [x1, hi_y])
        pts = np.array(list(xy.values()))
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(len(pts)) * 1e3
        if d.min() < BLOCK_SPACING:
            continue
        if pushed is not None:  # nothing else in the pushed block's path
            p = xy[pushed]
            if any(abs(q[0] - p[0]) < 0.07 and abs(q[1] - p[1]) < 0.2 for n, q in xy.items() if n != pushed):
                continue
        break
    else:
        raise RuntimeError(f"could not place {len(blocks)} blocks {BLOCK_SPACING} m apart in the region {region}")
    yaws = rng.uniform(-math.pi / 4, math.pi / 4, size=len(blocks))
    return {n: RigidTransform(RotationMatrix.MakeZRotation(yaw), [p[0], p[1], BLOCK_SIZE / 2 + 1e-4])
            for (n, p), yaw in zip(xy.items(), yaws)}


# -- the world as the predicates and the expert see it ------------------------------------

class WorldView:
    """Privileged read access to object poses, from a plant and its context."""

    def __init__(self, plant: MultibodyPlant, context: Context):
        self.plant, self.context = plant, context

    def body_pose(self, model: str, body: str | None = None) -> RigidTransform:
        instance = self.plant.GetModelInstanceByName(model)
        b = self.plant.GetBodyByName(body or model, instance)
        return self.plant.EvalBodyPoseInWorld(self.context, b)

    def drawer_opening(self) -> float:
        return float(self.plant.GetJointByName("drawer_slide").get_translation(self.context))

    def tcp_pose(self) -> RigidTransform:
        return self.plant.CalcRelativeTransform(self.context, self.plant.world_frame(), self.plant.GetFrameByName("tcp"))


def set_initial_state(plant: MultibodyPlant, context: Context, instance: TaskInstance, home_q: np.ndarray) -> None:
    """Write the instance's block poses, drawer opening and the arm's home pose into ``context``."""
    for name, X in instance.block_poses.items():
        plant.SetFreeBodyPose(context, plant.GetBodyByName(name), X)
    plant.GetJointByName("drawer_slide").set_translation(context, instance.drawer_opening)

    for name, q in zip(ARM_JOINTS, home_q):
        plant.GetJointByName(name).set_angle(context, float(q))
    for name in FINGER_JOINTS:
        plant.GetJointByName(name).set_translation(context, 0.04)


# -- success predicates -------------------------------------------------------------------

def _in_bin(world: WorldView, name: str) -> bool:
    p = world.body_pose(name).translation()
    c = world.body_pose("bin").translation()
    inner = BIN_INNER_HALF - BLOCK_SIZE / 2 + 0.01
    return bool(abs(p[0] - c[0]) < inner and abs(p[1] - c[1]) < inner and p[2] < c[2] + 0.06)


def _lifted(world: WorldView, inst: TaskInstance, min_height: float) -> bool:
    p = world.body_pose(inst.roles["block"]).translation()
    near_tcp = np.linalg.norm(world.tcp_pose().translation() - p) < 0.05
    return bool(p[2] >= min_height and near_tcp)


def _in_bin_all(world: WorldView, inst: TaskInstance) -> bool:
    return all(_in_bin(world, name) for name in inst.roles.values())


def _stacked(world: WorldView, inst: TaskInstance) -> bool:
    top = world.body_pose(inst.roles["block"]).translation()
    base = world.body_pose(inst.roles["base"]).translation()
    dz = top[2] - base[2]
    return bool(np.linalg.norm(top[:2] - base[:2]) < 0.025 and abs(dz - BLOCK_SIZE) < 0.01
                and base[2] < BLOCK_SIZE and np.linalg.norm(world.tcp_pose().translation() - top) > 0.04)


def _pushed(world: WorldView, inst: TaskInstance, distance: float) -> bool:
    name = inst.roles["block"]
    p = world.body_pose(name).translation()
    p0 = inst.block_poses[name].translation()
    sign = 1.0 if inst.choices["side"] == "left" else -1.0
    return bool(sign * (p[1] - p0[1]) >= distance and p[2] < BLOCK_SIZE)


def yaw_mod_90(R: RotationMatrix) -> float:
    """The yaw of a cube, modulo its 90-degree symmetry, in [-45, 45) degrees."""
    x = R.matrix()[:, 0]
    yaw = math.degrees(math.atan2(x[1], x[0]))
    return (yaw + 45.0) % 90.0 - 45.0


def _rotated(world: WorldView, inst: TaskInstance, angle_deg: float, tolerance_deg: float, max_shift: float) -> bool:
    name = inst.roles["block"]
    X = world.body_pose(name)
    X0 = inst.block_poses[name]
    turned = abs((yaw_mod_90(X.rotation()) - yaw_mod_90(X0.rotation()) + 45.0) % 90.0 - 45.0)
    # A cube turned by 45 degrees is as far from its start as the symmetry allows.
    upright = X.rotation().matrix()[2, 2] > 0.95 or abs(X.rotation().matrix()[2, :]).max() > 0.95
    shift = np.linalg.norm(X.translation()[:2] - X0.translation()[:2])
    released = np.linalg.norm(world.tcp_pose().translation() - X.translation()) > 0.04
    return bool(abs(turned - angle_deg) <= tolerance_deg and shift <= max_shift and upright
                and X.translation()[2] < BLOCK_SIZE and released)


def _drawer_open(world: WorldView, inst: TaskInstance, min_opening: float) -> bool:
    return world.drawer_opening() >= min_opening


def _drawer_closed(world: WorldView, inst: TaskInstance, max_opening: float) -> bool:
    return world.drawer_opening() <= max_opening


def _in_drawer(world: WorldView, inst: TaskInstance) -> bool:
    X_WD = world.body_pose("drawer_cabinet", "drawer")
    p = X_WD.inverse() @ world.body_pose(inst.roles["block"]).translation()
    inside = abs(p[0]) < 0.085 and abs(p[1]) < 0.09 and p[2] < 0.06
    return bool(inside and world.drawer_opening() > 0.05)


def _never(world: WorldView, inst: TaskInstance) -> bool:
    """For instructions outside the tasks: nothing to check, the rollout runs to its limit."""
    return False


PREDICATES: dict[str, Callable[..., bool]] = {
    "never": _never,
    "lifted": _lifted,
    "in_bin": _in_bin_all,
    "stacked": _stacked,
    "pushed": _pushed,
    "rotated": _rotated,
    "drawer_open": _drawer_open,
    "drawer_closed": _drawer_closed,
    "in_drawer": _in_drawer,
}


def check_success(world: WorldView, inst: TaskInstance) -> bool:
    spec = inst.spec.success
    return PREDICATES[spec.predicate](world, inst, **spec.params)
