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
from sdp_drake.provenance import project_relative, provenance
from sdp_drake.skills import NUM_SKILLS, SKILLS
from sdp_drake.stats import rate_with_interval
from sdp_drake.systems.chains import chain_seed, chain_summary, run_chain, sample_chain
from sdp_drake.systems.eval_job import EvalJob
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


def evaluate(job: EvalJob, out: str | Path, *, workers: int = 1, progress: bool = True,
             ray_address: str | None = None, resume: bool = False) -> dict:
    """Run ``job`` (:class:`~sdp_drake.systems.eval_job.EvalJob`); write ``out/results.json`` and
    ``out/results.md`` (and artefacts under ``out/episodes/``); return the results dict.

    ``ray_address`` (``"local"``, ``"auto"``, ``"HOST:6379"``, ``"ray://HOST:10001"``) runs the jobs
    on ``workers`` Ray actors instead of a local pool (:func:`sdp_drake.parallel.run_unordered`):
    the same results. Each finished job is kept in ``out/.jobs/`` until the results are written;
    ``resume`` goes on with an evaluation into ``out`` that was interrupted, running only the jobs
    it had not finished (the same options and weights are required), to the same results.
    """
    out = Path(out)
    if resume and (out / "results.json").exists():
        raise FileExistsError(f"{out} holds a finished evaluation (results.json); there is nothing to resume")
    if not (resume and (out / JOURNAL_FOLDER).exists()):
        _check_out(out)
    if workers < 1:
        raise ValueError(f"need workers >= 1, got {workers}")
    check_workers(workers, ray_address)
    task_list = resolve_tasks(job.tasks) if job.episodes else []
    allowed = _chain_tasks(job) if job.chains else []
    spec = policy_spec(job)
    scenario_run = run_scenario(spec.scenario, job.execute_steps)  # an out-of-range execute_steps fails here
    out.mkdir(parents=True, exist_ok=True)
    jobs = _job_list(job, spec, task_list, allowed, out / "episodes")
    prov = provenance(spec.checkpoint)  # sha256 and step of the weights, command, versions
    # the job list names every option that decides a result; the hash, the weights
    journal = JobJournal(out, repr((jobs, prov["checkpoint_sha256"] or spec.checkpoint)))
    finished = journal.open()
    start = time.perf_counter()
    done = [(i, rec, None) for i, rec in finished.items()]
    done = sorted(done + _run_jobs([j for j in jobs if j[0] not in finished], workers, progress, ray_address, journal))
    wall = time.perf_counter() - start
    errors = [(jobs[i], err) for i, rec, err in done if err is not None]
    if errors and len(errors) == len(jobs):
        raise RuntimeError(f"all {len(jobs)} jobs raised; the first:\n{errors[0][1]}")
    records = {i: rec for i, rec, _ in done if rec is not None}
    results = _summarise(jobs, records, errors, task_list, list(job.seeds), job.episodes, job.chains,
                         job.skill_analysis)
    results["config"] = _config_record(job, spec, task_list, allowed, workers, executed_steps(scenario_run))
    results["timing"] = {"wall_s": round(wall, 2), "jobs": len(jobs), "errors": len(errors),
                         "resumed_jobs": len(finished)}  # wall_s: this run's, without theirs
    results["provenance"] = prov
    if "steer" in results:
        plot_steer_matrix([b for e in results["steer"]["episodes"] for b in e["branches"]], str(out / "steer.png"))
    (out / "results.json").write_text(json.dumps(results, indent=1) + "\n")
    (out / "results.md").write_text(results_markdown(results))
    journal.remove()
    return results


def _chain_tasks(job: EvalJob) -> list[str]:
    """The job's chain tasks, resolved; ValueError for one that cannot be chained."""
    allowed = resolve_tasks(job.chain_tasks)
    bad = [t for t in allowed if t not in CHAIN_TASKS]
    if bad:
        raise ValueError(f"tasks {bad} cannot be chained; chainable: {', '.join(CHAIN_TASKS)}")
    sample_chain(np.random.default_rng(0), ["a", "b", "c", "d"], allowed)  # raises if they cannot chain
    return allowed


def policy_spec(job: EvalJob) -> PolicySpec:
    """What every worker builds for ``job``: the checkpoint resolved (or the callable imported) and
    the scene's scenario file; one line for a missing or bad one."""
    if job.policy is not None:
        resolve_policy(job.policy)  # a bad reference fails here, in one line
    ckpt = job.policy if job.policy is not None else _check_checkpoint(str(job.checkpoint))
    scen = str(Path(job.scenario).resolve()) if job.scenario is not None else GENERALIZATIONS[job.generalization]
    return PolicySpec(ckpt, scen, job.time_limit, job.threads, job.execute_steps, job.denoise_steps, job.sigma_range,
                      job.policy, HELD_OUT_PHRASINGS.get(job.generalization), job.skill_plan)


def _job_list(job: EvalJob, spec: PolicySpec, task_list: list[str], allowed: list[str], art_dir: Path) -> list[tuple]:
    """Every job the pool runs, numbered: episodes (with their artefact paths), chains, forced
    skills and steering forks."""
    jobs: list[tuple] = []
    first = job.seeds[0]
    for task in task_list:
        for seed in job.seeds:
            for i in range(job.episodes):
                kw: dict[str, Any] = {"want_gt": job.skill_analysis}
                if seed == first and i < job.artifact_episodes and (job.timeline or job.video or job.html):
                    art_dir.mkdir(exist_ok=True)
                    stem = str(art_dir / f"{task}_s{seed}_e{i}")
                    kw.update(timeline=f"{stem}_timeline.png" if job.timeline else None,
                              video=f"{stem}.{job.video}" if job.video else None,
                              html=f"{stem}.html" if job.html else None)
                jobs.append((len(jobs), "episode", (spec, task, seed, i), kw))
    for seed in job.seeds:
        for i in range(job.chains):
            jobs.append((len(jobs), "chain", (spec, seed, i, tuple(allowed)), {}))
    if job.force_skill_at is not None:
        for task in task_list:
            jobs.append((len(jobs), "forced", (spec, task, first, float(job.force_skill_at)), {}))
    if job.steer:
        for task in task_list:
            for seed in job.seeds:
                for i in range(min(job.steer_episodes, max(job.episodes, 1))):
                    jobs.append((len(jobs), "steer", (spec, task, seed, i, job.steer), {}))
    return jobs


def _config_record(job: EvalJob, spec: PolicySpec, task_list: list[str], allowed: list[str], workers: int,
                   execute_steps: int) -> dict[str, Any]:
    """The ``config`` entry of results.json: what was evaluated, on what, how."""
    ckpt = spec.checkpoint
    return {
        "checkpoint": project_relative(ckpt),
        "policy": EXPERT if ckpt == EXPERT else "callable" if job.policy else _variant(ckpt), "tasks": task_list,
        "episodes": job.episodes, "seeds": list(job.seeds), "workers": workers, "generalization": job.generalization,
        "scenario": project_relative(spec.scenario), "time_limit": job.time_limit, "chains": job.chains,
        "chain_tasks": allowed, "force_skill_at": job.force_skill_at, "steer": job.steer,
        "steer_episodes": job.steer_episodes if job.steer else None, "skill_plan": job.skill_plan,
        "phrasings": project_relative(spec.phrasings), "execute_steps": execute_steps,
        "denoise_steps": job.denoise_steps, "sigma_range": None if job.sigma_range is None else list(job.sigma_range),
    }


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
    if args.job is None and not args.tasks and not args.chains:
        raise CliError("give --tasks (and --episodes), --chains, or both")
    if args.tasks and args.episodes is None:
        raise CliError("--tasks needs --episodes")
    try:
        evaluate(EvalJob.from_args(args), args.out, workers=args.workers, progress=not args.no_progress,
                 ray_address=args.ray, resume=args.resume)
    except ValueError as exc:
        raise CliError(str(exc).splitlines()[0]) from None
    print((Path(args.out) / "results.md").read_text())
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "eval", usage="sdp-drake eval (--checkpoint C | --policy F | --job YAML) [--tasks T ... --episodes N] "
                      "--out DIR [options]",
        description="Evaluate a policy (or the expert) in closed loop into --out; the options are an EvalJob's "
                    "fields (systems/eval_job.py).")
    what = p.add_argument_group("what to evaluate, on which episodes")
    what.add_argument("--job", type=Path, default=None, metavar="YAML", help="an evaluation job file (no other "
                      "job option)")
    which = what.add_mutually_exclusive_group()
    which.add_argument("--checkpoint", metavar="C", help="a .safetensors file, a shipped name, or 'expert'")
    which.add_argument("--policy", metavar="MODULE:FUNCTION", help="a callable obs -> chunk (docs/gym.md)")
    what.add_argument("--tasks", nargs="+", default=None, metavar="T", help="task names, 'all' or 'long_horizon'")
    what.add_argument("--episodes", type=int, default=None, metavar="N", help="episodes per task and seed")
    what.add_argument("--seeds", type=int, nargs="+", default=[0], metavar="S", help="evaluation seeds (default 0)")
    what.add_argument("--chains", type=int, default=0, metavar="N", help="chains of 5 instructions per seed")
    what.add_argument("--chain-tasks", nargs="+", default=None, metavar="T", help="tasks chains draw from (default: all chainable)")
    what.add_argument("--generalization", choices=list(GENERALIZATIONS), default="none", metavar="G",
                      help=f"a scene variant: {', '.join(GENERALIZATIONS)}")
    what.add_argument("--scenario", type=Path, default=None, metavar="YAML", help="a scenario YAML instead")
    what.add_argument("--time-limit", type=float, default=None, metavar="S", help="seconds per episode (default: the task's)")
    policy = p.add_argument_group("the policy's sampler and skills")
    policy.add_argument("--execute-steps", type=int, default=None, metavar="N", help="actions run per chunk")
    add_sampler_arguments(policy)
    policy.add_argument("--threads", type=int, default=1, metavar="N", help="torch threads per worker (default 1)")
    policy.add_argument("--skill-analysis", action="store_true", help="router skills against the expert's")
    policy.add_argument("--force-skill-at", type=float, default=None, metavar="T", help="force each skill at T s")
    policy.add_argument("--steer", type=int, default=0, metavar="K", help="fork every skill at K moments (docs/skills.md)")
    policy.add_argument("--steer-episodes", type=int, default=1, metavar="N", help="episodes --steer forks")
    policy.add_argument("--skill-plan", default=None, metavar="PLAN", help="'skill:seconds, ...' instead of the router")
    art = p.add_argument_group("artefacts of the first episodes")
    art.add_argument("--timeline", action="store_true", help="a skill timeline PNG")
    art.add_argument("--video", choices=["mp4", "avi"], default=None, help="a camera video")
    art.add_argument("--html", action="store_true", help="a Meshcat recording")
    art.add_argument("--artifact-episodes", type=int, default=1, metavar="N", help="per task, at the first seed")
    run = p.add_argument_group("how to run it")
    run.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory (must not exist or be empty)")
    run.add_argument("--resume", action="store_true", help="go on with an interrupted evaluation into --out")
    run.add_argument("--workers", type=int, default=1, metavar="N", help="parallel worker processes (default 1)")
    add_ray_argument(run)
    add_renderer_argument(run)
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=_run_cli)
