"""The scripted expert's demonstration episode, as collection runs it (``sdp-drake collect``'s
default episode function): a plain, randomised, mid-task, noise-injected or chained episode of a
task from a seed, recorded with camera frames or as states."""

from __future__ import annotations

from dataclasses import replace
from functools import lru_cache
from typing import Any

from pydrake.geometry import Meshcat

from sdp_drake.data_recipe import CollectJob, SceneRandomization
from sdp_drake.demos import Episode
from sdp_drake.skills import SKILL_INDEX
from sdp_drake.systems.chains import run_after_chain
from sdp_drake.systems.excursions import added_seconds
from sdp_drake.systems.expert import ExpertOptions
from sdp_drake.systems.rollout import ClosedLoop, EpisodeResult, build_closed_loop, episode_from_result, run_episode
from sdp_drake.systems.scenario import Scenario, load_scenario, scenario_fingerprint, scenario_json, scenario_with
from sdp_drake.systems.scene import randomized_instance
from sdp_drake.systems.tasks import TaskInstance, load_task, sample_instance

_WORKER_LOOPS: dict[str, ClosedLoop] = {}


def run_expert_episode(task: str, seed: int, meshcat_html: str | None = None, images: bool = True,
                       **options: Any) -> Episode | None:
    """One expert demonstration of ``task`` from ``seed``: an Episode, or None if it failed.

    ``options`` are the fields of a :class:`~sdp_drake.data_recipe.CollectJob` (what
    :func:`~sdp_drake.systems.collect.episode_options` passes), checked as the job checks them.
    With ``action_noise`` or ``grasp_offset`` > 0 the executed chunks are perturbed and the
    recorded actions are not (:meth:`ScriptedExpert.set_task`). ``excursions``: that many single
    skills executed from states along the plan and undone, their ticks marked in the Episode's
    ``forced_skills`` (:mod:`sdp_drake.systems.excursions`), each way lasting ``excursion_seconds``.
    With ``max_seconds`` only the episode's first seconds are simulated and recorded (a start
    scene: the Episode is marked unfinished, see :func:`episode_from_result`), kept unless the
    expert gave up by then. With ``from_skill`` as well, the ``max_seconds`` are recorded from
    the ``skill_onset``-th time the expert starts that skill (a mid-task scene: e.g. ``"move
    up"``, 1 in stack_blocks is the lift after the grasp, before the move to the base), kept
    when the expert got there and recorded them all. ``block_region`` replaces the task file's
    region the blocks are drawn from (see :func:`sample_instance`). ``randomize`` (a
    :class:`~sdp_drake.data_recipe.SceneRandomization`) draws the episode's colours,
    distractors, camera pose, light and phrasing from ``seed``. ``after_tasks`` N > 0: the episode
    starts where N chained tasks drawn from ``seed`` left the scene (the arm, drawer and blocks
    as the last one left them, :func:`~sdp_drake.systems.chains.run_after_chain`); kept when the
    chain and the episode succeed. ``images=False`` renders nothing: the Episode holds the
    positions each tick's frames are rendered from and the scene as JSON (a state file,
    :mod:`sdp_drake.systems.render`).

    The closed loop is built once per process and reused (diagrams do not pickle, so every
    collection worker builds its own); a randomised scene builds its own for each episode, or,
    without images, one for each set of objects (colours, camera and light change no physics)."""
    job = CollectJob("", task, 1, **{k: v for k, v in options.items() if v is not None})
    if job.after_tasks:
        if meshcat_html:
            raise ValueError("after_tasks cannot be combined with meshcat_html")
        result = run_after_chain(_worker_loop(None, None, images), task, seed, job.after_tasks)
        if result is not None and not images:
            result.scene = _scene_json(None)
        return None if result is None else episode_from_result(result)
    region = None if job.block_region is None else list(job.block_region)
    if job.randomize.active:
        loop, instance, colour_words, scene = _randomized_loop(task, seed, job.scenario, job.randomize, region,
                                                               meshcat_html, images)
        scene_json = None if images else scenario_json(scene)
    else:
        loop, colour_words = _worker_loop(job.scenario, meshcat_html, images), None
        instance = sample_instance(load_task(task), seed, block_region=region)
        scene_json = None if images else _scene_json(job.scenario)
    result = _expert_rollout(loop, instance, meshcat_html, job)
    if result is not None:
        result.colour_words, result.scene = colour_words, scene_json
    return None if result is None else episode_from_result(result, finished=result.finished)


@lru_cache(maxsize=4)
def _scene_json(scenario: str | None) -> str:
    """The JSON of the scene that a plain episode of ``scenario`` renders, parsed once a process."""
    return scenario_json(load_scenario(scenario) if scenario else load_scenario())


def _worker_loop(scenario: str | None, meshcat_html: str | None, images: bool = True) -> ClosedLoop:
    """This process's closed loop of ``scenario`` (default: the default scene), built once;
    ``images=False``: one that renders nothing."""
    key = f"{scenario}|{meshcat_html is not None}|{images}"
    if key not in _WORKER_LOOPS:
        meshcat = Meshcat() if meshcat_html else None
        loaded = load_scenario(scenario) if scenario else load_scenario()
        _WORKER_LOOPS[key] = build_closed_loop(loaded if images else scenario_with(loaded, render_cameras=False),
                                               meshcat=meshcat)
    return _WORKER_LOOPS[key]


def _physics_loop(scene: Scenario, base: Scenario) -> ClosedLoop:
    """This process's loop for ``scene`` rendering nothing, shared by every scene with its objects:
    colours, cameras and light only change what a camera sees."""
    physics = scenario_with(scene, render_cameras=False, cameras=base.cameras, table_rgba=None,
                            light_intensity=base.light_intensity, light_rgb=base.light_rgb,
                            objects=[replace(o, rgba=None) for o in scene.objects])
    key = f"physics|{scenario_fingerprint(physics)}"
    if key not in _WORKER_LOOPS:
        _WORKER_LOOPS[key] = build_closed_loop(physics)
    return _WORKER_LOOPS[key]


def _randomized_loop(task: str, seed: int, scenario: str | None, options: SceneRandomization,
                     block_region: list[float] | None, meshcat_html: str | None, images: bool = True):
    """A closed loop over episode ``seed``'s randomised scene, its task instance, colour words and
    scenario (``images=False``: a shared loop that renders nothing, :func:`_physics_loop`)."""
    base = load_scenario(scenario) if scenario else load_scenario()
    scene, instance = randomized_instance(task, seed, base, options, block_region)
    if images or meshcat_html:
        loop = build_closed_loop(scene.scenario, meshcat=Meshcat() if meshcat_html else None)
    else:
        loop = _physics_loop(scene.scenario, base)
    return loop, instance, scene.colour_words, scene.scenario


def _expert_rollout(loop: ClosedLoop, instance: TaskInstance, meshcat_html: str | None,
                    job: CollectJob) -> EpisodeResult | None:
    """The expert's rollout of ``instance`` as :func:`run_expert_episode` records it under ``job``'s
    options, or None when it is not kept; ``finished`` set on the result."""
    expert = ExpertOptions(job.action_noise, job.grasp_offset, job.excursions, job.excursion_seconds)
    if job.from_skill is not None:
        rows = max(1, round(job.max_seconds / loop.station.scenario.policy_period))
        result = run_episode(loop, instance, meshcat_html=meshcat_html, stop_on_success=False,
                             from_skill=(SKILL_INDEX[job.from_skill], job.skill_onset), max_rows=rows, expert=expert)
        kept = len(result.rows) == rows and not loop.policy.failed
        result.finished = False
        return result if kept else None
    cut_short = job.max_seconds is not None
    limit = job.max_seconds if cut_short else instance.spec.time_limit + added_seconds(job.excursions,
                                                                                      job.excursion_seconds)
    result = run_episode(loop, instance, meshcat_html=meshcat_html, time_limit=limit,
                         stop_on_success=not cut_short, expert=expert)
    if cut_short:
        result.finished = False
        return None if loop.policy.failed else result
    return result if result.success else None
