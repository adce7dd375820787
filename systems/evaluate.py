"""Evaluate a policy in closed loop: ``sdp-drake eval``.

* Success rate per task, mean +- std over seeds (the paper's tables), as JSON and Markdown.
  Episode ``i`` of seed ``s`` uses the task instance of :func:`~sdp_drake.systems.scene.episode_seed`
  ``(s, i)`` (collection uses the same derivation: keep evaluation seeds apart from the seeds
  the training data was collected with) and the policy's sampler is seeded from it too, so
  results do not depend on the number of workers.
* ``checkpoint="expert"`` runs the scripted expert through the same pipeline, and
  ``policy="MODULE:FUNCTION"`` any Python callable ``obs -> chunk`` (docs/gym.md).
* Chain mode (CALVIN-style): chains of 5 instructions in one scene without reset
  (:mod:`.chains`).
* Visual generalisation: an unseen object as the task's block, or distractor objects.
* Per-episode artefacts: skill timeline PNG (with the expert's ground truth), camera video
  with the skill overlaid, Meshcat HTML recording.
* Skill analysis: agreement (after the best one-to-one matching) and NMI between the router's
  skills and the expert's; forced-skill experiments through the ``skill_override`` input
  (:mod:`.steer`).

Workers (``spawn`` processes, or Ray actors with ``ray_address``: :mod:`sdp_drake.parallel`) each
build their own diagrams once and reuse them across episodes, as in :mod:`.collect`.
"""

from __future__ import annotations

import argparse
import json
import math
import time
import traceback
from collections.abc import Sequence
from contextlib import closing
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from sdp_drake.analysis import (
    format_mean_std,
    markdown_table,
    mean_std,
    normalized_mutual_information,
    plot_skill_timeline,
    skill_agreement,
    write_video,
)
from sdp_drake.chain_tasks import CHAIN_LENGTH, CHAIN_TASKS
from sdp_drake.checkpoint_names import resolve_checkpoint
from sdp_drake.errors import CliError
from sdp_drake.job_journal import FOLDER as JOURNAL_FOLDER, JobJournal
from sdp_drake.parallel import add_ray_argument, check_workers, run_unordered
from sdp_drake.policy.checkpoint import read_metadata
from sdp_drake.policy.diffusion import check_sigma_range
from sdp_drake.provenance import project_relative, provenance
from sdp_drake.skills import NUM_SKILLS, SKILLS
from sdp_drake.stats import rate_with_interval
from sdp_drake.systems.chains import chain_seed, chain_summary, run_chain, sample_chain
from sdp_drake.systems.policy_loop import EXPERT, PolicySpec, closed_loop, episode_instance, expert_labels
from sdp_drake.systems.policy_system import resolve_policy
from sdp_drake.systems.renderer import add_renderer_argument, apply_renderer
from sdp_drake.systems.rollout import run_episode
from sdp_drake.systems.scenario import executed_steps
from sdp_drake.systems.scene import GENERALIZATIONS, HELD_OUT_PHRASINGS, run_scenario
from sdp_drake.systems.sdp_policy import add_sampler_arguments
from sdp_drake.systems.skill_plan import parse_plan, run_skill_plan
from sdp_drake.systems.steer import plot_steer_matrix, run_forced_job, run_steer_job, steer_markdown, steer_summary
from sdp_drake.systems.tasks import load_task, load_task_file

# ===================================================================== single episodes

def run_eval_episode(spec: PolicySpec, task: str, seed: int, index: int, *, want_gt: bool = False,
                     timeline: str | None = None, video: str | None = None, html: str | None = None) -> dict:
    """One evaluation episode; returns its JSON record (artefacts are written to the paths given)."""

    loop = closed_loop(spec, cameras=video is not None, html=html is not None)
    loop.record_frames = video is not None  # otherwise the cameras render only what the policy reads
    instance = episode_instance(loop, task, seed, index, spec.phrasings)
    start = time.perf_counter()
    if spec.skill_plan is not None:

        result = run_skill_plan(loop, instance, parse_plan(spec.skill_plan), meshcat_html=html)
    else:
        result = run_episode(loop, instance, time_limit=spec.time_limit, meshcat_html=html)
    wall = time.perf_counter() - start
    skills = result.skills
    record: dict[str, Any] = {
        "task": task, "seed": seed, "index": index, "instance_seed": instance.seed, "instruction": instance.instruction,
        "roles": instance.roles, "success": bool(result.success), "duration_s": round(result.duration, 3),
        "wall_s": round(wall, 3), "ticks": len(skills), "skills": skills.tolist(), "artefacts": {},
    }
    if want_gt or timeline:
        gt = skills.copy() if spec.is_expert else expert_labels(spec, instance, len(skills))
        record["gt_skills"] = gt.tolist()
    if timeline:
        status = "success" if result.success else "failure"
        plot_skill_timeline(result.times, skills, np.asarray(record["gt_skills"]), timeline,
                            title=f"{task} (seed {seed}, episode {index}, {status}): {instance.instruction}")
        record["artefacts"]["timeline"] = timeline
    if video:
        rows = result.rows
        write_video([r["static_rgb"] for r in rows], [r["wrist_rgb"] for r in rows], skills, video,
                    fps=round(1.0 / loop.station.scenario.policy_period))
        record["artefacts"]["video"] = video
    if html:
        record["artefacts"]["html"] = html
    return record


# ===================================================================== the pool

def _job(job: tuple) -> tuple[int, dict | None, str | None]:
    """Run one job in a worker; exceptions come back as text (a diverging episode is counted)."""

    index, kind, args, kwargs = job
    try:

        fn = {"episode": run_eval_episode, "chain": _chain_job, "forced": run_forced_job, "steer": run_steer_job}[kind]
        return index, fn(*args, **kwargs), None
    except Exception:
        return index, None, traceback.format_exc()


def _chain_job(spec: PolicySpec, seed: int, index: int, allowed: Sequence[str]) -> dict:
    record = run_chain(closed_loop(spec), chain_seed(seed, index), allowed, spec.time_limit)
    record.update(eval_seed=seed, index=index)
    return record


def _run_jobs(jobs: list[tuple], workers: int, progress: bool, ray_address: str | None = None,
              journal: JobJournal | None = None) -> list[tuple[int, dict | None, str | None]]:
    """Every job's (index, record, error), in job order; each record kept in ``journal`` as it comes."""

    bar = tqdm(total=len(jobs), desc="eval", unit="job", disable=not progress, dynamic_ncols=True)
    results = []
    try:
        # closing(): the workers are stopped on Ctrl-C too
        with closing(run_unordered(_job, jobs, workers, ray_address=ray_address)) as done:
            for r in done:
                results.append(r)
                if journal is not None and r[1] is not None:  # a job that raised runs again on resume
                    journal.record(r[0], r[1])
                bar.update(1)
    finally:
        bar.close()
    return sorted(results, key=lambda r: r[0])


# ===================================================================== the evaluation

def resolve_tasks(tasks: Sequence[str]) -> list[str]:
    """Task names, with ``all`` and ``long_horizon`` expanded; KeyError for an unknown one."""

    out: list[str] = []
    for t in tasks:
        names = ([s.name for s in load_task_file().tasks] if t == "all" else
                 [s.name for s in load_task_file().tasks if s.long_horizon] if t == "long_horizon" else
                 [load_task(t).name])
        out += [n for n in names if n not in out]
    return out


def _check_out(out: Path) -> None:
    if (out / JOURNAL_FOLDER).is_dir():
        raise FileExistsError(f"{out} holds an interrupted evaluation; --resume goes on with it, or use another --out")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise FileExistsError(f"{out} exists and is not an empty directory; refusing to overwrite it")


def _check_checkpoint(checkpoint: str) -> str:
    if checkpoint == EXPERT:
        return EXPERT

    try:
        path = resolve_checkpoint(checkpoint)  # a file, or a shipped name (sdp_default, ...)
    except FileNotFoundError as exc:
        raise FileNotFoundError(f"{exc}, or 'expert'") from None
    read_metadata(path)  # a file that is not a checkpoint fails here, in one line
    return str(path.resolve())


def evaluate(checkpoint: str | Path | None, tasks: Sequence[str], episodes: int, seeds: Sequence[int],
             out: str | Path, *,
             workers: int = 1, generalization: str = "none", scenario: str | Path | None = None, chains: int = 0,
             chain_tasks: Sequence[str] = CHAIN_TASKS, time_limit: float | None = None, timeline: bool = False,
             video: str | None = None, html: bool = False, artifact_episodes: int = 1,
             skill_analysis: bool = False, force_skill_at: float | None = None, threads: int = 1,
             execute_steps: int | None = None, denoise_steps: int | None = None,
             sigma_range: tuple[float, float] | None = None, progress: bool = True,
             policy: str | None = None, steer: int = 0, steer_episodes: int = 1,
             skill_plan: str | None = None, ray_address: str | None = None, resume: bool = False) -> dict:
    """Evaluate ``checkpoint`` (a policy file or ``"expert"``), or instead ``policy``, a callable
    ``obs -> chunk`` named ``MODULE:FUNCTION`` or ``FILE.py:FUNCTION`` (docs/gym.md); write
    ``out/results.json`` and ``out/results.md`` (and artefacts under ``out/episodes/``); return
    the results dict.

    ``video`` is a container suffix (``"mp4"`` or ``"avi"``) or None. Artefacts are made for the
    first ``artifact_episodes`` episodes of each task at the first seed. ``execute_steps`` n
    executes the first n actions of every chunk before the policy predicts again;
    ``denoise_steps`` samples each chunk in that many diffusion steps and ``sigma_range``
    ((sigma_min, sigma_max)) over that noise range (None: the checkpoint's). ``steer`` K > 0
    forces every skill at K moments of each of the first ``steer_episodes`` episodes of each
    task and seed and scores the motion (:mod:`.steer`); ``skill_plan`` (``"skill:seconds,
    ..."``) runs every episode as that plan instead of the router's choices. ``ray_address``
    (``"local"``, ``"auto"``, ``"HOST:6379"``, ``"ray://HOST:10001"``) runs the jobs on ``workers``
    Ray actors instead of a local pool (:func:`sdp_drake.parallel.run_unordered`): the same results.
    Each finished job is kept in ``out/.jobs/`` until the results are written; ``resume`` goes on
    with an evaluation into ``out`` that was interrupted, running only the jobs it had not
    finished (the same options and weights are required), to the same results.
    """

    out = Path(out)
    if resume and (out / "results.json").exists():
        raise FileExistsError(f"{out} holds a finished evaluation (results.json); there is nothing to resume")
    if not (resume and (out / JOURNAL_FOLDER).exists()):
        _check_out(out)
    if episodes < 0 or (episodes == 0 and not chains) or chains < 0 or workers < 1 or not seeds:
        raise ValueError(f"need episodes >= 1 (or chains >= 1), workers >= 1 and at least one seed; got "
                         f"episodes={episodes}, chains={chains}, workers={workers}, seeds={list(seeds)}")
    check_workers(workers, ray_address)
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds must be distinct and non-negative, got {list(seeds)}")
    if generalization not in GENERALIZATIONS:
        raise KeyError(f"unknown generalization {generalization!r}; choose one of {', '.join(GENERALIZATIONS)}")
    if scenario is not None and generalization != "none":
        raise ValueError("give either --scenario or --generalization, not both")
    if denoise_steps is not None and denoise_steps < 1:
        raise ValueError(f"denoise_steps must be >= 1, got {denoise_steps}")
    if sigma_range is not None:

        check_sigma_range(*sigma_range)
        sigma_range = (float(sigma_range[0]), float(sigma_range[1]))
    if video not in (None, "mp4", "avi"):
        raise ValueError(f"video format must be mp4 or avi, got {video!r}")
    task_list = resolve_tasks(tasks) if episodes else []
    allowed = resolve_tasks(chain_tasks) if chains else []
    bad = [t for t in allowed if t not in CHAIN_TASKS]
    if bad:
        raise ValueError(f"tasks {bad} cannot be chained; chainable: {', '.join(CHAIN_TASKS)}")
    if chains:
        sample_chain(np.random.default_rng(0), ["a", "b", "c", "d"], allowed)  # raises if they cannot chain
    if (checkpoint is None) == (policy is None):
        raise ValueError("give a checkpoint or a policy (MODULE:FUNCTION), one of them")
    if policy is not None:

        resolve_policy(policy)  # a bad reference fails here, in one line
    ckpt = policy if policy is not None else _check_checkpoint(str(checkpoint))
    scen = str(Path(scenario).resolve()) if scenario is not None else GENERALIZATIONS[generalization]
    scenario_run = run_scenario(scen, execute_steps)  # an out-of-range execute_steps fails here
    forcing = [flag for flag, on in (("--force-skill-at", force_skill_at is not None), ("--steer", steer),
                                     ("--skill-plan", skill_plan is not None)) if on]
    if forcing and (ckpt == EXPERT or policy is not None):
        raise ValueError(f"{forcing[0]} needs a learned policy checkpoint (the expert and callables ignore "
                         "skill_override)")
    if steer < 0 or steer_episodes < 1:
        raise ValueError(f"steer must be >= 0 and steer_episodes >= 1, got {steer} and {steer_episodes}")
    if skill_plan is not None:

        parse_plan(skill_plan)  # a bad plan fails here, in one line
    spec = PolicySpec(ckpt, scen, time_limit, threads, execute_steps, denoise_steps, sigma_range, policy,
                      HELD_OUT_PHRASINGS.get(generalization), skill_plan)

    out.mkdir(parents=True, exist_ok=True)
    art_dir = out / "episodes"
    jobs: list[tuple] = []
    for task in task_list:
        for seed in seeds:
            for i in range(episodes):
                kw: dict[str, Any] = {"want_gt": skill_analysis}
                if seed == seeds[0] and i < artifact_episodes and (timeline or video or html):
                    art_dir.mkdir(exist_ok=True)
                    stem = str(art_dir / f"{task}_s{seed}_e{i}")
                    kw.update(timeline=f"{stem}_timeline.png" if timeline else None,
                              video=f"{stem}.{video}" if video else None, html=f"{stem}.html" if html else None)
                jobs.append((len(jobs), "episode", (spec, task, seed, i), kw))
    for seed in seeds:
        for i in range(chains):
            jobs.append((len(jobs), "chain", (spec, seed, i, tuple(allowed)), {}))
    if force_skill_at is not None:
        for task in task_list:
            jobs.append((len(jobs), "forced", (spec, task, seeds[0], float(force_skill_at)), {}))
    if steer:
        for task in task_list:
            for seed in seeds:
                for i in range(min(steer_episodes, max(episodes, 1))):
                    jobs.append((len(jobs), "steer", (spec, task, seed, i, steer), {}))

    prov = provenance(ckpt)  # sha256 and step of the weights, command, versions
    # the job list names every option that decides a result; the hash, the weights
    journal = JobJournal(out, repr((jobs, prov["checkpoint_sha256"] or ckpt)))
    finished = journal.open()
    start = time.perf_counter()
    done = [(i, rec, None) for i, rec in finished.items()]
    done = sorted(done + _run_jobs([j for j in jobs if j[0] not in finished], workers, progress, ray_address, journal))
    wall = time.perf_counter() - start
    errors = [(jobs[i], err) for i, rec, err in done if err is not None]
    if errors and len(errors) == len(jobs):
        raise RuntimeError(f"all {len(jobs)} jobs raised; the first:\n{errors[0][1]}")
    records = {i: rec for i, rec, _ in done if rec is not None}
    results = _summarise(jobs, records, errors, task_list, list(seeds), episodes, chains, skill_analysis)
    results["config"] = {
        "checkpoint": project_relative(ckpt), "policy": EXPERT if ckpt == EXPERT else "callable" if policy else _variant(ckpt),
        "tasks": task_list,
        "episodes": episodes, "seeds": list(seeds), "workers": workers, "generalization": generalization,
        "scenario": project_relative(scen), "time_limit": time_limit, "chains": chains, "chain_tasks": allowed,
        "force_skill_at": force_skill_at, "steer": steer, "steer_episodes": steer_episodes if steer else None,
        "skill_plan": skill_plan, "phrasings": project_relative(spec.phrasings), "execute_steps": executed_steps(scenario_run),
        "denoise_steps": denoise_steps, "sigma_range": None if sigma_range is None else list(sigma_range),
    }
    results["timing"] = {"wall_s": round(wall, 2), "jobs": len(jobs), "errors": len(errors),
                         "resumed_jobs": len(finished)}  # wall_s: this run's, without theirs
    results["provenance"] = prov
    if "steer" in results:

        plot_steer_matrix([b for e in results["steer"]["episodes"] for b in e["branches"]], str(out / "steer.png"))
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    (out / "results.md").write_text(results_markdown(results))
    journal.remove()
    return results


def _variant(path: str) -> str:
    return read_metadata(path)["variant"]


def _stat(per_seed: dict[int, float]) -> dict:
    m, s = mean_std(list(per_seed.values()))
    return {"mean": m, "std": s, "per_seed": {str(k): v for k, v in per_seed.items()}}


def _skill_match(eps: list[dict]) -> dict:
    """Agreement (after the best one-to-one matching) and NMI of the router's skills with the
    expert's over the ticks of ``eps`` that have both."""
    mine = [e for e in eps if "gt_skills" in e]
    pred = np.concatenate([e["skills"] for e in mine]) if mine else np.zeros(0, int)
    gt = np.concatenate([e["gt_skills"] for e in mine]) if mine else np.zeros(0, int)
    acc, mapping = skill_agreement(pred, gt)
    return {"agreement": acc, "nmi": normalized_mutual_information(pred, gt),
            "mapping": {SKILLS[p] if p < NUM_SKILLS else str(p): SKILLS[g] for p, g in mapping.items()},
            "ticks": int(((pred >= 0) & (gt >= 0)).sum())}


def _summarise(jobs, records, errors, task_list, seeds, episodes, chains, skill_analysis) -> dict:
    res: dict[str, Any] = {"tasks": {}, "errors": [{"job": list(j[2][1:]) if j[1] != "episode" else
                                                    [j[2][1], j[2][2], j[2][3]], "kind": j[1],
                                                    "traceback": e} for j, e in errors]}

    eps = [records[j[0]] for j in jobs if j[1] == "episode" and j[0] in records]
    failed_jobs = {(j[2][1], j[2][2], j[2][3]) for j, _ in errors if j[1] == "episode"}
    for task in task_list:
        per_seed = {}
        for seed in seeds:
            mine = [e for e in eps if e["task"] == task and e["seed"] == seed]
            n_err = sum(1 for (t, s, _) in failed_jobs if t == task and s == seed)
            # an episode that raised counts as a failure of the policy's run
            per_seed[seed] = sum(e["success"] for e in mine) / max(1, len(mine) + n_err)
        entry = {"long_horizon": load_task(task).long_horizon, "success_rate": _stat(per_seed),
                 "episodes": [{k: v for k, v in e.items() if k not in ("skills", "gt_skills")}
                              for e in eps if e["task"] == task]}
        if skill_analysis:
            entry["skill_analysis"] = _skill_match([e for e in eps if e["task"] == task])
        res["tasks"][task] = entry
    if skill_analysis and task_list:  # pooled over every task's ticks: one figure per policy
        res["skill_analysis"] = _skill_match(eps)
    if task_list:
        res["average"] = _stat({s: float(np.mean([res["tasks"][t]["success_rate"]["per_seed"][str(s)]
                                                  for t in task_list])) for s in seeds})
        walls = [e["wall_s"] for e in eps]
        res["episode_wall_s"] = {"mean": float(np.mean(walls)), "max": float(np.max(walls))} if walls else {}
    if chains:
        chain_recs = [records[j[0]] for j in jobs if j[1] == "chain" and j[0] in records]
        chain_err = {(j[2][1]) for j, _ in errors if j[1] == "chain"}
        per_seed = {}
        for seed in seeds:
            completed = [c["completed"] for c in chain_recs if c["eval_seed"] == seed]
            completed += [0] * sum(1 for j, _ in errors if j[1] == "chain" and j[2][1] == seed)
            per_seed[seed] = chain_summary(completed)
        res["chains"] = {
            "length": CHAIN_LENGTH, "chains_per_seed": chains,
            "in_a_row": [_stat({s: per_seed[s]["in_a_row"][k] for s in seeds}) for k in range(CHAIN_LENGTH)],
            "average_length": _stat({s: per_seed[s]["average_length"] for s in seeds}),
            "rollouts": chain_recs, "raised": len(chain_err),
        }
    forced = [records[j[0]] for j in jobs if j[1] == "forced" and j[0] in records]
    if forced:
        res["forced_skill"] = forced
    steered_eps = [records[j[0]] for j in jobs if j[1] == "steer" and j[0] in records]
    if steered_eps:

        res["steer"] = {**steer_summary(steered_eps), "episodes": steered_eps}
    return res


def results_markdown(res: dict) -> str:
    """The Markdown report: success table, chains, skill analysis, forced skills."""
    cfg = res["config"]
    seeds = cfg["seeds"]
    lines = [f"# Evaluation of `{Path(cfg['checkpoint']).name}` ({cfg['policy']})", "",
             (f"{cfg['episodes']} episodes per task and seed" if res["tasks"] else f"{cfg['chains']} chains per seed")
             + f", seeds {seeds}; generalization: "
             f"{cfg['generalization']}; scenario: {cfg['scenario'] or 'default'}"
             f"{'; time limit ' + str(cfg['time_limit']) + ' s' if cfg['time_limit'] else ''}"
             f"{'; ' + str(cfg['execute_steps']) + ' actions executed per chunk' if cfg.get('execute_steps') else ''}"
             f"{'; ' + str(cfg['denoise_steps']) + ' denoising steps per chunk' if cfg.get('denoise_steps') else ''}"
             f"{'; sampler sigmas %g to %g' % tuple(cfg['sigma_range']) if cfg.get('sigma_range') else ''}"
             f"{'; skill plan: ' + cfg['skill_plan'] if cfg.get('skill_plan') else ''}.",
             ""]
    if res["tasks"]:
        lines += ["## Success rate (%), mean ± std over seeds, and the pooled episodes with a 95% Wilson interval", ""]
        header = ["Task", "Success", "Episodes [95% interval]"] + [f"seed {s}" for s in seeds]
        rows = []
        for task, e in res["tasks"].items():
            per = e["success_rate"]["per_seed"]
            name = f"{task} (long-horizon)" if e["long_horizon"] else task
            k = sum(round(v * cfg["episodes"]) for v in per.values())
            rows.append([name, format_mean_std(list(per.values())), rate_with_interval(k, cfg["episodes"] * len(per))]
                        + [f"{100 * per[str(s)]:.1f}" for s in seeds])
        per = res["average"]["per_seed"]
        k = sum(round(v * cfg["episodes"]) for e in res["tasks"].values() for v in e["success_rate"]["per_seed"].values())
        n = cfg["episodes"] * len(seeds) * len(res["tasks"])
        rows.append(["**Average**", f"**{format_mean_std(list(per.values()))}**", f"**{rate_with_interval(k, n)}**"]
                    + [f"{100 * per[str(s)]:.1f}" for s in seeds])
        lines += [markdown_table(header, rows)]
    if "chains" in res:
        c = res["chains"]
        lines += [f"## Chains of {c['length']} instructions ({c['chains_per_seed']} per seed)", "",
                  "Success rate (%) for k tasks in a row and the average length, mean ± std over seeds.", ""]
        header = [f"{k}" for k in range(1, c["length"] + 1)] + ["Avg. Len."]
        row = [format_mean_std(list(s["per_seed"].values())) for s in c["in_a_row"]]
        row.append(format_mean_std(list(c["average_length"]["per_seed"].values()), percent=False, digits=2))
        lines += [markdown_table(["Tasks in a row"] + header, [["chains"] + row])]
    analysed = {t: e["skill_analysis"] for t, e in res["tasks"].items() if "skill_analysis" in e}
    if analysed:
        lines += ["## Router skills vs the expert's ground truth", "",
                  "Agreement after the best one-to-one matching of skills, and normalised mutual information.", ""]
        if "skill_analysis" in res:
            analysed["**all tasks**"] = res["skill_analysis"]
        rows = [[t, "-" if math.isnan(a["agreement"]) else f"{100 * a['agreement']:.1f}",
                 "-" if math.isnan(a["nmi"]) else f"{a['nmi']:.3f}", a["ticks"]] for t, a in analysed.items()]
        lines += [markdown_table(["Task", "Agreement (%)", "NMI", "Ticks"], rows)]
    for f in res.get("forced_skill", []):
        lines += [f"## Forced skills: {f['task']} at t = {f['t_force']} s", "", f"Instruction: *{f['instruction']}*", ""]
        rows = [[b["forced_name"], SKILLS[b["reported"]] if 0 <= b["reported"] < NUM_SKILLS else b["reported"],
                 *(f"{100 * v:+.1f}" for v in b["executed_dp"]), f"{b['rotation_deg']:.1f}",
                 f"{1000 * b['gripper_change_m']:+.1f}"] for b in f["branches"]]
        lines += [markdown_table(["Forced", "Reported", "dx (cm)", "dy (cm)", "dz (cm)", "Rotation (deg)",
                                  "Gripper (mm)"], rows)]
    if "steer" in res:

        lines += steer_markdown(res["steer"])
    if res.get("errors"):
        lines += [f"{len(res['errors'])} job(s) raised (counted as failures); see results.json.", ""]
    return "\n".join(lines)


# ===================================================================== command line

def _run_cli(args: argparse.Namespace) -> int:
    apply_renderer(args)

    if not args.tasks and not args.chains:
        raise CliError("give --tasks (and --episodes), --chains, or both")
    if args.tasks and args.episodes is None:
        raise CliError("--tasks needs --episodes")
    if args.time_limit is not None and args.time_limit <= 0:
        raise CliError(f"--time-limit must be > 0, got {args.time_limit}")
    try:
        res = evaluate(args.checkpoint, args.tasks or [], args.episodes or 0, args.seeds, args.out,
                       workers=args.workers, generalization=args.generalization, scenario=args.scenario,
                       chains=args.chains, chain_tasks=args.chain_tasks or CHAIN_TASKS, time_limit=args.time_limit,
                       timeline=args.timeline, video=args.video, html=args.html,
                       artifact_episodes=args.artifact_episodes, skill_analysis=args.skill_analysis,
                       force_skill_at=args.force_skill_at, threads=args.threads, execute_steps=args.execute_steps,
                       denoise_steps=args.denoise_steps, sigma_range=args.sigma_range,
                       progress=not args.no_progress, policy=args.policy, steer=args.steer,
                       steer_episodes=args.steer_episodes, skill_plan=args.skill_plan, ray_address=args.ray,
                       resume=args.resume)
    except ValueError as exc:
        raise CliError(str(exc).splitlines()[0]) from None
    print((Path(args.out) / "results.md").read_text())
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "eval",
        description="Evaluate a policy checkpoint (or the scripted expert) in closed loop: success rate per task, "
                    "mean ± std over seeds, as results.json and results.md in --out.")
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--checkpoint", help="policy .safetensors file or shipped name (sdp_default, sdp_scratch, "
                       "lcdp_scratch, dp_default), or 'expert'")
    which.add_argument("--policy", metavar="MODULE:FUNCTION",
                       help="a Python callable obs -> chunk (or FILE.py:FUNCTION), scored on the same protocol "
                            "(docs/gym.md)")
    p.add_argument("--tasks", nargs="+", default=None, help="task names, 'all' or 'long_horizon'")
    p.add_argument("--episodes", type=int, default=None, help="episodes per task and seed")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="evaluation seeds (default 0)")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes (default 1)")
    add_ray_argument(p)
    p.add_argument("--out", type=Path, required=True, help="output directory (must not exist or be empty)")
    p.add_argument("--resume", action="store_true",
                   help="go on with an interrupted evaluation into --out: keep the jobs it finished, run the "
                        "others (the same command and weights; without one to go on with, start afresh)")
    p.add_argument("--chains", type=int, default=0, help="chains of 5 instructions per seed (CALVIN-style)")
    p.add_argument("--chain-tasks", nargs="+", default=None,
                   help=f"tasks chains draw from (default: {' '.join(CHAIN_TASKS)})")
    p.add_argument("--generalization", choices=list(GENERALIZATIONS), default="none",
                   help="none, unseen (purple block as the task's block), unseen_shape (an orange cylinder, "
                        "named so), distractors, camera (the static "
                        "camera moved 4 cm and turned 5 degrees) or phrasing (held-out instruction wordings)")
    p.add_argument("--scenario", type=Path, default=None, help="a scenario YAML instead of --generalization")
    p.add_argument("--time-limit", type=float, default=None, help="seconds per episode/subtask (default: the task's)")
    p.add_argument("--timeline", action="store_true", help="skill timeline PNG per artefact episode")
    p.add_argument("--video", choices=["mp4", "avi"], default=None, help="camera video per artefact episode")
    p.add_argument("--html", action="store_true", help="Meshcat recording (HTML) per artefact episode")
    p.add_argument("--artifact-episodes", type=int, default=1,
                   help="artefacts for the first N episodes of each task at the first seed (default 1)")
    p.add_argument("--skill-analysis", action="store_true",
                   help="agreement and NMI of the router's skills with the expert's (runs the expert per episode)")
    p.add_argument("--force-skill-at", type=float, default=None, metavar="T",
                   help="force each skill at time T (s) in episode 0 of each task and measure the motion")
    p.add_argument("--steer", type=int, default=0, metavar="K",
                   help="force every skill at K moments of the first --steer-episodes episodes of each task and "
                        "seed, and score whether the arm does that skill (docs/skills.md)")
    p.add_argument("--steer-episodes", type=int, default=1, metavar="N", help="episodes per task and seed --steer "
                   "forks (default 1)")
    p.add_argument("--skill-plan", default=None, metavar="PLAN",
                   help="run every episode as this plan, 'skill:seconds, ...', forced through skill_override")
    p.add_argument("--threads", type=int, default=1, help="torch threads per worker (default 1)")
    p.add_argument("--execute-steps", type=int, default=None, metavar="N",
                   help="execute the first N actions of each chunk, then predict again (default: all)")
    add_sampler_arguments(p)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")

    add_renderer_argument(p)
    p.set_defaults(run=_run_cli)
