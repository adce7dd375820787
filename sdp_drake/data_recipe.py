"""Data recipes: the collection jobs behind a training set, as a file.

``configs/data/NAME.yaml`` lists groups of collection jobs; ``sdp-drake collect --recipe
configs/data/NAME.yaml --out data/NAME`` runs them into ``data/NAME/GROUP/TASK.hdf5``::

    description: what this data is for
    jobs:
      - group: demos                 # whole demonstrations
        tasks: [pick_block, push_block]
        episodes: 30                 # attempts per task (failures are dropped)
        seed: 0
      - group: noise                 # the arm pushed off the plan, the labels leading back
        tasks: {pick_block: 60, open_drawer: 30}   # episodes per task
        seed: 1
        action_noise: 0.02

Every option of ``sdp-drake collect`` is a job key (``action_noise``, ``grasp_offset``,
``max_seconds``, ``from_skill``, ``skill_onset``, ``block_region``, ``scenario``, ``excursions``,
``after_tasks``), and so is
``randomize``: the per-episode scene randomisation of systems/scene.py (``colours``,
``distractors``, ``camera_jitter_m``, ``camera_jitter_deg``, ``lighting``, ``phrasings``). Re-running a
recipe skips each file collected to the end with the same options, goes on with one that was
interrupted (its ``FILE.parts`` beside it, marked after every attempt) from its first attempt not
finished, collects again one interrupted under other options, and refuses a finished file
collected with other options, so that a folder never mixes two recipes (nor two stations:
the scenario's fingerprint is one of the options a file records).
"""

from __future__ import annotations

import typing
from dataclasses import asdict, dataclass, field, fields, make_dataclass
from pathlib import Path
from typing import Any

from sdp_drake.chain_tasks import CHAIN_TASKS
from sdp_drake.skills import SKILL_INDEX
from sdp_drake.typed_config import ConfigError, check_at_least, check_count, from_mapping, load_yaml_mapping, unknown_key_message


@dataclass(frozen=True)
class SceneRandomization:
    """What collection draws per episode (systems/scene.py; all off by default: the
    evaluation's scene)."""

    colours: bool = False
    distractors: int = 0
    camera_jitter_m: float = 0.0
    camera_jitter_deg: float = 0.0
    lighting: bool = False
    phrasings: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.distractors <= 4:  # systems/scene.py has 4 distractor shapes
            raise ValueError(f"distractors must be in [0, 4], got {self.distractors}")
        if self.camera_jitter_m < 0 or self.camera_jitter_deg < 0:
            raise ValueError("camera_jitter_m and camera_jitter_deg must be >= 0")

    @property
    def active(self) -> bool:
        return self != SceneRandomization()


@dataclass(frozen=True)
class CollectJob:
    """One collection: ``episodes`` attempts of ``task`` into ``GROUP/TASK.hdf5``, from a recipe
    entry or ``sdp-drake collect``'s flags, and passed whole to the workers. Checked when made:
    ValueError, one line naming the field."""

    group: str                      # the recipe group, the file's folder ("" on the command line)
    task: str                       # the task (`sdp-drake tasks`)
    episodes: int                   # attempts; the failed ones are dropped
    seed: int = 0                   # run seed: attempt i has the instance seed episode_seed(seed, i)
    action_noise: float = 0.0       # m: random walk of the executed free-space chunks (labels stay on the plan)
    grasp_offset: float = 0.0       # m: descents, grasps and releases executed up to this far off the plan
    max_seconds: float | None = None  # record only this long: each episode's start, or from from_skill
    from_skill: str | None = None   # record max_seconds from the skill_onset-th start of this skill (mid-task)
    skill_onset: int = 1            # which start of from_skill
    block_region: tuple[float, float, float, float] | None = None  # blocks drawn here, not in the task file's region
    scenario: str | None = None     # scenario YAML (None: the default scene)
    randomize: SceneRandomization = SceneRandomization()  # per-episode colours, distractors, camera, light, wording
    excursions: int = 0             # single skills executed from states along the plan and undone, per episode
    excursion_seconds: float = 1.0  # s each way of an excursion lasts (systems/excursions.py), at least a chunk
    after_tasks: int = 0            # start where this many chained tasks left the scene (a chainable task, alone)

    def __post_init__(self) -> None:
        if self.episodes < 1:
            raise ValueError(f"episodes must be >= 1, got {self.episodes}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        for name in ("action_noise", "grasp_offset"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.max_seconds is not None and not self.max_seconds > 0.0:
            raise ValueError(f"max_seconds must be > 0, got {self.max_seconds}")
        if self.from_skill is not None:
            if self.from_skill not in SKILL_INDEX:
                raise ValueError(f"from_skill: unknown skill {self.from_skill!r}; one of {', '.join(SKILL_INDEX)}")
            if self.max_seconds is None:
                raise ValueError("from_skill needs max_seconds: how long to record from the skill's onset")
        if self.skill_onset < 1:
            raise ValueError(f"skill_onset must be >= 1, got {self.skill_onset}")
        check_count("excursions", self.excursions)
        if self.excursions and self.from_skill is not None:  # a mid-task scene's rows start at a skill's onset
            raise ValueError("excursions cannot be combined with from_skill (mid-task scenes)")
        check_at_least("excursion_seconds", self.excursion_seconds, 1.0, "one chunk")
        if self.excursion_seconds != 1.0 and not self.excursions:
            raise ValueError("excursion_seconds needs excursions > 0")
        region = self.block_region
        if region is not None:
            region = tuple(float(v) for v in region)
            if len(region) != 4 or not (region[0] < region[1] and region[2] < region[3]):
                raise ValueError(f"block_region must be [x_min, x_max, y_min, y_max] with min < max, got {list(region)}")
            object.__setattr__(self, "block_region", region)
        if isinstance(self.randomize, dict):
            object.__setattr__(self, "randomize", SceneRandomization(**self.randomize))
        self._check_after_tasks()

    def _check_after_tasks(self) -> None:
        """``after_tasks`` (N >= 0): when > 0 the task is chainable and no other scene option is set."""
        if not check_count("after_tasks", self.after_tasks):
            return
        if self.task not in CHAIN_TASKS:
            raise ValueError(f"after_tasks: {self.task!r} cannot follow a chain; chainable: {', '.join(CHAIN_TASKS)}")
        others = {"scenario": self.scenario, "action_noise": self.action_noise, "grasp_offset": self.grasp_offset,
                  "max_seconds": self.max_seconds, "from_skill": self.from_skill, "block_region": self.block_region,
                  "randomize": self.randomize.active, "excursions": self.excursions}
        given = sorted(k for k, v in others.items() if v not in (None, 0, 0.0, False))
        if given:
            raise ValueError(f"after_tasks cannot be combined with {', '.join(given)}")

    @property
    def path(self) -> Path:
        """The file this job writes, relative to the recipe's output folder."""
        return Path(self.group) / f"{self.task}.hdf5"

    def recorded_options(self) -> dict[str, Any]:
        """What a file collected by this job records of its options (``collection_options``)."""
        return {"task": self.task, "seed": self.seed, "action_noise": self.action_noise,
                "grasp_offset": self.grasp_offset, "max_seconds": self.max_seconds,
                "from_skill": self.from_skill,
                "skill_onset": self.skill_onset if self.from_skill is not None else None,
                "block_region": None if self.block_region is None else list(self.block_region),
                "episodes": self.episodes,
                "randomize": asdict(self.randomize) if self.randomize.active else None,
                "excursions": self.excursions, "excursion_seconds": self.excursion_seconds,
                "after_tasks": self.after_tasks}

    def as_dict(self) -> dict[str, Any]:
        """The job as a recipe entry of one task (what a recipe's output folder records)."""
        d = asdict(self)
        d["block_region"] = None if self.block_region is None else list(self.block_region)
        return d


# A recipe entry as written: one group, several tasks (a list, or {task: episodes}), and the
# options of CollectJob shared by them.
_JobGroup = make_dataclass("_JobGroup", [
    ("group", str), ("tasks", list[str] | dict[str, int]), ("episodes", int | None, field(default=None)),
    *[(f.name, typing.get_type_hints(CollectJob)[f.name], field(default=f.default))
      for f in fields(CollectJob) if f.name not in ("group", "task", "episodes")],
], frozen=True)


@dataclass(frozen=True)
class DataRecipe:
    path: Path
    description: str
    jobs: tuple[CollectJob, ...]

    @property
    def name(self) -> str:
        return self.path.stem

    def files(self, out: str | Path) -> list[Path]:
        """The data files this recipe collects into folder ``out``."""
        return [Path(out) / job.path for job in self.jobs]


def load_recipe(path: str | Path, known_tasks: list[str] | None = None) -> DataRecipe:
    """Read and check a recipe; ConfigError (one line, naming the file) on any problem."""
    path = Path(path)
    raw = load_yaml_mapping(path)
    for key in raw:
        if key not in ("description", "jobs"):
            raise ConfigError(f"{path}: {unknown_key_message(str(key), ['description', 'jobs'])}")
    entries = raw.get("jobs")
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{path}: 'jobs' must be a non-empty list of collection groups")
    jobs: list[CollectJob] = []
    seen: dict[Path, str] = {}
    for n, entry in enumerate(entries, 1):
        label = entry.get("group", "?") if isinstance(entry, dict) else "?"
        where = f"{path}: job {n} ({label})"
        spec = from_mapping(_JobGroup, entry, where)
        jobs_here = _expand(spec, where, known_tasks)
        for job in jobs_here:
            if job.path in seen:
                raise ConfigError(f"{where}: writes {job.path}, as {seen[job.path]} does")
            seen[job.path] = where.split(": ", 1)[1]
        jobs += jobs_here
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"{path}: description: expected str, got {description!r}")
    return DataRecipe(path, description, tuple(jobs))


def _expand(spec: Any, where: str, known_tasks: list[str] | None) -> list[CollectJob]:
    if not spec.group or Path(spec.group).is_absolute() or ".." in Path(spec.group).parts:
        raise ConfigError(f"{where}: group must be a relative folder name, got {spec.group!r}")
    if isinstance(spec.tasks, dict):
        if spec.episodes is not None:
            raise ConfigError(f"{where}: give episodes per task in 'tasks' or once in 'episodes', not both")
        counts = dict(spec.tasks)
    else:
        if spec.episodes is None:
            raise ConfigError(f"{where}: missing required key 'episodes' (or give tasks as {{task: episodes}})")
        counts = {t: spec.episodes for t in spec.tasks}
    if not counts:
        raise ConfigError(f"{where}: tasks is empty")
    for task, episodes in counts.items():
        if known_tasks is not None and task not in known_tasks:
            raise ConfigError(f"{where}: unknown task {task!r}; one of {', '.join(known_tasks)}")
        if episodes < 1:
            raise ConfigError(f"{where}: {task}: episodes must be >= 1, got {episodes}")
    shared = {k: getattr(spec, k) for k in (f.name for f in fields(spec)) if k not in ("tasks", "episodes")}
    try:
        return [CollectJob(task=task, episodes=episodes, **shared) for task, episodes in counts.items()]
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None
