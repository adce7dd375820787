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
``randomize``: the per-episode scene randomisation of systems/randomize.py (``colours``,
``distractors``, ``camera_jitter_m``, ``camera_jitter_deg``, ``lighting``, ``phrasings``). Re-running a
recipe skips each file collected to the end with the same options, goes on with one that was
interrupted (its ``FILE.parts`` beside it, marked after every attempt) from its first attempt not
finished, collects again one interrupted under other options, and refuses a finished file
collected with other options, so that a folder never mixes two recipes (nor two stations:
the scenario's fingerprint is one of the options a file records).
"""

from __future__ import annotations

import shutil
import time
import typing
from dataclasses import asdict, dataclass, field, fields, make_dataclass
from pathlib import Path
from typing import Any

import yaml

from sdp_drake.demos import collection_options, data_attrs, parts_dir, read_progress
from sdp_drake.skills import SKILL_INDEX
from sdp_drake.typed_config import ConfigError, from_mapping, load_yaml_mapping, unknown_key_message


@dataclass(frozen=True)
class SceneRandomization:
    """What collection draws per episode (systems/randomize.py; all off by default: the
    evaluation's scene)."""

    colours: bool = False
    distractors: int = 0
    camera_jitter_m: float = 0.0
    camera_jitter_deg: float = 0.0
    lighting: bool = False
    phrasings: bool = False

    def __post_init__(self) -> None:
        if not 0 <= self.distractors <= 4:  # systems/randomize.py has 4 distractor shapes
            raise ValueError(f"distractors must be in [0, 4], got {self.distractors}")
        if self.camera_jitter_m < 0 or self.camera_jitter_deg < 0:
            raise ValueError("camera_jitter_m and camera_jitter_deg must be >= 0")

    @property
    def active(self) -> bool:
        return self != SceneRandomization()


@dataclass(frozen=True)
class CollectJob:
    """One collection: ``episodes`` attempts of ``task`` into ``GROUP/TASK.hdf5``."""

    group: str
    task: str
    episodes: int
    seed: int = 0
    action_noise: float = 0.0
    grasp_offset: float = 0.0
    max_seconds: float | None = None
    from_skill: str | None = None
    skill_onset: int = 1
    block_region: tuple[float, float, float, float] | None = None
    scenario: str | None = None
    randomize: SceneRandomization = SceneRandomization()
    excursions: int = 0
    after_tasks: int = 0

    @property
    def path(self) -> Path:
        """The file this job writes, relative to the recipe's output folder."""
        return Path(self.group) / f"{self.task}.hdf5"

    def collect_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of :func:`sdp_drake.systems.collect.collect_demos` besides task/episodes/out."""
        kwargs = asdict(self)
        for key in ("group", "task", "episodes"):
            kwargs.pop(key)
        kwargs["block_region"] = None if self.block_region is None else list(self.block_region)
        kwargs["randomize"] = asdict(self.randomize) if self.randomize.active else None
        return kwargs

    def recorded_options(self) -> dict[str, Any]:
        """What a file collected by this job records of its options (``collection_options``)."""
        return {"task": self.task, "seed": self.seed, "action_noise": self.action_noise,
                "grasp_offset": self.grasp_offset, "max_seconds": self.max_seconds,
                "from_skill": self.from_skill,
                "skill_onset": self.skill_onset if self.from_skill is not None else None,
                "block_region": None if self.block_region is None else list(self.block_region),
                "episodes": self.episodes,
                "randomize": asdict(self.randomize) if self.randomize.active else None,
                "excursions": self.excursions, "after_tasks": self.after_tasks}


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
    if spec.seed < 0:
        raise ConfigError(f"{where}: seed must be >= 0, got {spec.seed}")
    if spec.action_noise < 0 or spec.grasp_offset < 0:
        raise ConfigError(f"{where}: action_noise and grasp_offset must be >= 0")
    if spec.max_seconds is not None and not spec.max_seconds > 0:
        raise ConfigError(f"{where}: max_seconds must be > 0, got {spec.max_seconds}")
    if spec.from_skill is not None:
        if spec.from_skill not in SKILL_INDEX:
            raise ConfigError(f"{where}: from_skill: unknown skill {spec.from_skill!r}; one of {', '.join(SKILL_INDEX)}")
        if spec.max_seconds is None:
            raise ConfigError(f"{where}: from_skill needs max_seconds: how long to record from the skill's onset")
    if spec.skill_onset < 1:
        raise ConfigError(f"{where}: skill_onset must be >= 1, got {spec.skill_onset}")
    if spec.excursions < 0 or (spec.excursions and spec.from_skill is not None):
        raise ConfigError(f"{where}: excursions must be >= 0, and cannot be combined with from_skill")
    region = spec.block_region
    if region is not None and not (region[0] < region[1] and region[2] < region[3]):
        raise ConfigError(f"{where}: block_region must be [x_min, x_max, y_min, y_max] with min < max, got {list(region)}")
    if spec.after_tasks:
        from sdp_drake.systems.collect import check_after_tasks

        for task in counts:
            try:
                check_after_tasks(spec.after_tasks, task, action_noise=spec.action_noise, grasp_offset=spec.grasp_offset,
                                  max_seconds=spec.max_seconds, from_skill=spec.from_skill, block_region=region,
                                  scenario=spec.scenario, randomize=spec.randomize.active, excursions=spec.excursions)
            except ValueError as exc:
                raise ConfigError(f"{where}: {exc}") from None
    shared = {k: v for k, v in asdict(spec).items() if k not in ("tasks", "episodes")}
    shared["block_region"] = region
    shared["randomize"] = spec.randomize
    return [CollectJob(task=task, episodes=episodes, **shared) for task, episodes in counts.items()]


def _first_other_option(job: CollectJob, target: Path, images: bool = True) -> tuple[str, Any, Any] | None:
    """The first collection option ``target`` records otherwise than ``job`` asks (with camera
    images, or as a state file): its name, the recorded value and the job's."""
    recorded = collection_options(data_attrs(target).get("env_args", {}))
    wanted = {**job.recorded_options(), "images": "rgb" if images else "none"}
    if "station" in recorded:  # files collected before it was recorded are taken as they are
        from sdp_drake.systems.collect import station_fingerprint

        wanted["station"] = station_fingerprint(job.scenario)
    absent = {"episodes": wanted["episodes"], "excursions": 0, "after_tasks": 0,  # files from before these were recorded
              "images": "rgb"}
    differ = [k for k, v in wanted.items() if recorded.get(k, absent.get(k)) != v]
    return (differ[0], recorded.get(differ[0]), wanted[differ[0]]) if differ else None


def job_state(job: CollectJob, out: Path, images: bool = True) -> str:
    """"done", "todo", "resume" (a FILE.parts beside it, marked by the same job) or "interrupted"
    (one left by other options or by a writer without marks: collected again); ConfigError for a
    finished file collected with other options than the job's."""
    target = out / job.path
    if parts_dir(target).exists():
        resumable = (read_progress(target) is not None and target.exists()
                     and _first_other_option(job, target, images) is None)
        return "resume" if resumable else "interrupted"
    if not target.exists():
        return "todo"
    if other := _first_other_option(job, target, images):
        k, value, wanted = other
        if k == "station":
            raise ConfigError(f"{target} exists but was collected on another station (scenario fingerprint {value}, "
                              f"now {wanted}: a camera, an object or a step changed); "
                              "move it away or use another --out")
        raise ConfigError(f"{target} exists but was collected with {k}={value!r}, the recipe asks for "
                          f"{wanted!r}; move it away or use another --out")
    return "done"


def recipe_status(recipe: DataRecipe, out: str | Path, images: bool = True) -> list[dict[str, Any]]:
    """Per job, without collecting: its file, :func:`job_state` and the attempts made of its
    ``episodes`` (a file to be redone, "interrupted", counts none)."""
    out = Path(out)
    rows = []
    for job in recipe.jobs:
        state = job_state(job, out, images)
        made = {"done": job.episodes, "resume": (read_progress(out / job.path) or {}).get("next_index", 0)}
        rows.append({"file": job.path.as_posix(), "state": state, "attempts_made": made.get(state, 0),
                     "attempts": job.episodes})
    return rows


def format_status(recipe: DataRecipe, out: str | Path, rows: list[dict[str, Any]]) -> str:
    """:func:`recipe_status` as a summary line and one line per file."""
    count = {k: sum(r["state"] == k for r in rows) for k in ("done", "resume", "interrupted", "todo")}
    made, total = sum(r["attempts_made"] for r in rows), sum(r["attempts"] for r in rows)
    width = max(len(r["file"]) for r in rows)
    lines = [f"{recipe.path} into {out}: {count['done']} of {len(rows)} files done, {count['resume']} to go on "
             f"with, {count['interrupted'] + count['todo']} to collect; {made:,} of {total:,} attempts made "
             f"({100 * made / max(total, 1):.0f}%)"]
    lines += [f"  {r['state']:<11} {r['file']:<{width}}  {r['attempts_made']}/{r['attempts']}" for r in rows]
    return "\n".join(lines)


def run_recipe(recipe: DataRecipe, out: str | Path, workers: int = 1, progress: bool = True,
               run_episode: Any = None, ray_address: str | None = None, images: bool = True) -> list[dict[str, Any]]:
    """Collect every job of ``recipe`` not yet done into ``out`` (with ``run_episode``, default
    the scripted expert, ``ray_address`` and ``images``: see ``collect_demos``); returns one
    summary per job."""
    from sdp_drake.parallel import check_workers, ray_session
    from sdp_drake.systems.collect import collect_demos

    check_workers(workers, ray_address)
    out = Path(out)
    states = [job_state(job, out, images) for job in recipe.jobs]  # every mismatch refused before any work
    out.mkdir(parents=True, exist_ok=True)
    (out / "recipe.yaml").write_text(yaml.safe_dump(
        {"recipe": recipe.path.as_posix(), "description": recipe.description,
         "jobs": [_job_dict(j) for j in recipe.jobs]}, sort_keys=False))
    summaries = []
    with ray_session(ray_address, workers):  # one Ray instance (or connection) for every file
        for job, state in zip(recipe.jobs, states):
            target = out / job.path
            if state == "done":
                summaries.append({"file": str(job.path), "skipped": True})
                continue
            if state == "interrupted":
                target.unlink(missing_ok=True)
                shutil.rmtree(parts_dir(target))
            target.parent.mkdir(parents=True, exist_ok=True)
            start = time.perf_counter()
            summary = collect_demos(job.task, job.episodes, target, workers=workers, progress=progress,
                                    run_episode=run_episode, ray_address=ray_address, resume=state == "resume",
                                    images=images, **job.collect_kwargs())
            print(f"{job.path}: {summary.line()}", flush=True)
            summaries.append({"file": str(job.path), "skipped": False, "successes": summary.successes,
                              "attempts": summary.attempts, "wall_time_s": time.perf_counter() - start})
    return summaries


def _job_dict(job: CollectJob) -> dict[str, Any]:
    d = asdict(job)
    d["block_region"] = None if job.block_region is None else list(job.block_region)
    return d
