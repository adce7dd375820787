"""One evaluation as a typed job: what ``sdp-drake eval`` runs, built from its flags or from a
YAML file (``--job FILE``, the field names as keys), checked when made and passed whole to
:func:`~sdp_drake.systems.evaluate.evaluate`."""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields
from pathlib import Path

from sdp_drake.chain_tasks import CHAIN_TASKS
from sdp_drake.policy.diffusion import check_sigma_range
from sdp_drake.systems.policy_loop import EXPERT
from sdp_drake.systems.scene import GENERALIZATIONS
from sdp_drake.systems.skill_plan import parse_plan
from sdp_drake.typed_config import from_mapping, load_yaml_mapping


@dataclass(frozen=True)
class EvalJob:
    """One evaluation. ValueError, in one line, for a field out of range or a combination that
    cannot run; files (the checkpoint, the scenario, a callable policy) are read when it runs."""

    checkpoint: str | None = None        # a policy file, a shipped name (sdp_default, ...) or "expert"
    policy: str | None = None            # or a callable obs -> chunk, MODULE:FUNCTION or FILE.py:FUNCTION
    tasks: tuple[str, ...] = ()          # task names, "all" or "long_horizon"
    episodes: int = 0                    # episodes per task and seed
    seeds: tuple[int, ...] = (0,)        # evaluation seeds: episode i of seed s is episode_seed(s, i)
    generalization: str = "none"         # a scene variant of scene.GENERALIZATIONS
    scenario: str | None = None          # or a scenario YAML of one's own
    chains: int = 0                      # chains of 5 instructions per seed
    chain_tasks: tuple[str, ...] = CHAIN_TASKS  # the tasks chains draw from
    time_limit: float | None = None      # seconds per episode or subtask (None: the task's)
    execute_steps: int | None = None     # actions executed per chunk before predicting again (None: all)
    denoise_steps: int | None = None     # diffusion sampling steps per chunk (None: the checkpoint's)
    sigma_range: tuple[float, float] | None = None  # the sampler's (sigma_min, sigma_max) (None: the checkpoint's)
    threads: int = 1                     # torch threads per worker
    skill_analysis: bool = False         # agreement and NMI with the expert's skills (runs the expert per episode)
    force_skill_at: float | None = None  # force each skill at this time in episode 0 of each task
    steer: int = 0                       # force every skill at this many moments of an episode
    steer_episodes: int = 1              # episodes per task and seed that --steer forks
    skill_plan: str | None = None        # "skill:seconds, ..." run instead of the router's choices
    timeline: bool = False               # skill timeline PNG per artefact episode
    video: str | None = None             # camera video per artefact episode: "mp4" or "avi"
    html: bool = False                   # Meshcat recording per artefact episode
    artifact_episodes: int = 1           # artefacts for the first N episodes of each task at the first seed

    def __post_init__(self) -> None:
        for name in ("tasks", "seeds", "chain_tasks"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        if self.episodes < 0 or (self.episodes == 0 and not self.chains) or self.chains < 0 or not self.seeds:
            raise ValueError(f"need episodes >= 1 (or chains >= 1) and at least one seed; got episodes={self.episodes}, "
                             f"chains={self.chains}, seeds={list(self.seeds)}")
        if any(s < 0 for s in self.seeds) or len(set(self.seeds)) != len(self.seeds):
            raise ValueError(f"seeds must be distinct and non-negative, got {list(self.seeds)}")
        if self.generalization not in GENERALIZATIONS:
            raise KeyError(f"unknown generalization {self.generalization!r}; choose one of {', '.join(GENERALIZATIONS)}")
        if self.scenario is not None and self.generalization != "none":
            raise ValueError("give either --scenario or --generalization, not both")
        if self.time_limit is not None and self.time_limit <= 0:
            raise ValueError(f"time_limit must be > 0, got {self.time_limit}")
        if self.denoise_steps is not None and self.denoise_steps < 1:
            raise ValueError(f"denoise_steps must be >= 1, got {self.denoise_steps}")
        if self.sigma_range is not None:
            check_sigma_range(*self.sigma_range)
            object.__setattr__(self, "sigma_range", (float(self.sigma_range[0]), float(self.sigma_range[1])))
        if self.video not in (None, "mp4", "avi"):
            raise ValueError(f"video format must be mp4 or avi, got {self.video!r}")
        if (self.checkpoint is None) == (self.policy is None):
            raise ValueError("give a checkpoint or a policy (MODULE:FUNCTION), one of them")
        forcing = [flag for flag, on in (("--force-skill-at", self.force_skill_at is not None), ("--steer", self.steer),
                                         ("--skill-plan", self.skill_plan is not None)) if on]
        if forcing and self.checkpoint == EXPERT:
            raise ValueError(f"{forcing[0]} needs a learned policy checkpoint or a callable (the expert ignores "
                             "skill_override)")
        if self.steer < 0 or self.steer_episodes < 1:
            raise ValueError(f"steer must be >= 0 and steer_episodes >= 1, got {self.steer} and {self.steer_episodes}")
        if self.skill_plan is not None:
            parse_plan(self.skill_plan)  # a bad plan fails here, in one line

    @classmethod
    def from_file(cls, path: str | Path) -> EvalJob:
        """The job a YAML file describes (keys: the field names); ConfigError naming the file."""
        return from_mapping(cls, load_yaml_mapping(path), str(path))

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> EvalJob:
        """The job ``sdp-drake eval``'s flags describe, or ``--job FILE`` with none of them given."""
        values = {f.name: getattr(args, f.name) for f in fields(cls)}
        values.update(tasks=tuple(args.tasks or ()), episodes=args.episodes or 0, seeds=tuple(args.seeds),
                      chain_tasks=tuple(args.chain_tasks or CHAIN_TASKS),
                      scenario=None if args.scenario is None else str(args.scenario),
                      sigma_range=None if args.sigma_range is None else tuple(args.sigma_range))
        if args.job is None:
            return cls(**values)
        given = [f"--{f.name.replace('_', '-')}" for f in fields(cls) if values[f.name] != f.default]
        if given:
            raise ValueError(f"--job sets every evaluation option itself; drop {', '.join(given)}")
        return cls.from_file(args.job)
