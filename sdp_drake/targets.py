"""The robust policy's targets, read off one evaluation suite (scripts/evaluate_suite.sh's folder):
each target, what was measured with its 95% interval, and whether it is met and by how much.

`sdp-drake targets results/current/<checkpoint> [--scene protocol=DIR ...] [--lcdp DIR] [--dp DIR] [--out FILE]`

Rates pool episodes (Wilson intervals); the scenes that must hold "90% of the in-distribution
rate" are paired with the protocol on the same episodes, their ratio is the scene's successes
over the protocol's on those episodes, with the exact McNemar p beside it. A scene not yet
evaluated is listed as not run, never as met.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sdp_drake.analysis import markdown_table, print_report
from sdp_drake.comparison import episode_outcomes, group_counts, load_results, paired_counts
from sdp_drake.stats import rate_with_interval

# The targets of "One recipe, one run" (single-step, long-horizon, unseen objects, the share of
# the in-distribution rate the other scenes keep, chain length, main job) and of "skills that steer".
SINGLE_STEP, LONG_HORIZON, UNSEEN, KEPT_SHARE = 0.90, 0.80, 0.70, 0.90
CHAIN_LENGTH, MAIN_JOB_SUCCESSES, STEERABLE = 3.0, 9, 0.90
KEPT_SCENES = {"distractors": "two distractors", "camera": "static camera moved and tilted",
               "phrasing": "held-out phrasings"}
UNSEEN_SCENES = {"unseen": "purple block", "unseen_shape": "orange cylinder"}


@dataclass(frozen=True)
class TargetRow:
    """One target: ``met`` is None where its evaluation is not there."""
    target: str
    goal: str
    measured: str
    met: bool | None
    margin: str = ""


def _not_run(target: str, goal: str, where: Path) -> TargetRow:
    return TargetRow(target, goal, f"not run ({where} missing)", None)


def _p(p: float) -> str:
    return "p < 0.01" if p < 0.01 else f"p = {p:.2f}"


def _points(rate: float, goal: float) -> str:
    return f"{100 * (rate - goal):+.1f} points"


def _results(path: Path) -> dict[str, Any] | None:
    return load_results(path) if (path / "results.json").is_file() else None


def protocol_rows(folder: Path, label: str) -> list[TargetRow]:
    """Single-step >= 90% and long-horizon >= 80% of one protocol evaluation."""
    res = _results(folder)
    rows = []
    for group, long_horizon, goal in (("single-step", False, SINGLE_STEP), ("long-horizon", True, LONG_HORIZON)):
        target = f"{group}, {label}"
        if res is None:
            rows.append(_not_run(target, f">= {goal:.0%}", folder))
            continue
        k, n = group_counts(res, long_horizon, res["config"]["episodes"])
        if not n:
            rows.append(TargetRow(target, f">= {goal:.0%}", f"no {group} episodes in {folder}", None))
            continue
        rows.append(TargetRow(target, f">= {goal:.0%}", rate_with_interval(k, n), k / n >= goal, _points(k / n, goal)))
    return rows


def unseen_row(folder: Path, what: str) -> TargetRow:
    """An unseen object named in the instruction: >= 70% of the block-task episodes."""
    target, goal = f"unseen object: {what}", f">= {UNSEEN:.0%}"
    res = _results(folder)
    if res is None:
        return _not_run(target, goal, folder)
    outcomes = episode_outcomes(res)
    k, n = sum(outcomes.values()), len(outcomes)
    if not n:
        return TargetRow(target, goal, f"no episodes in {folder}", None)
    return TargetRow(target, goal, rate_with_interval(k, n), k / n >= UNSEEN, _points(k / n, UNSEEN))


def kept_share_row(protocol: dict[str, Any] | None, folder: Path, what: str) -> TargetRow:
    """A changed scene keeps >= 90% of the protocol's successes on the same episodes."""
    target, goal = what, f">= {KEPT_SHARE:.0%} of in-distribution"
    res = _results(folder)
    if res is None or protocol is None:
        return _not_run(target, goal, folder if res is None else Path("the protocol"))
    scene, base = episode_outcomes(res), episode_outcomes(protocol)
    keys = sorted(scene.keys() & base.keys())
    if not keys:
        return TargetRow(target, goal, "no episodes shared with the protocol", None)
    c = paired_counts(base, scene, keys)  # a: the protocol, b: the scene
    k_scene, k_base = c.b, c.a
    share = k_scene / k_base if k_base else math.nan
    measured = (f"{rate_with_interval(k_scene, len(keys))} against the protocol's "
                f"{rate_with_interval(k_base, len(keys))}: {share:.0%} kept, McNemar {_p(c.mcnemar_p)}"
                if k_base else f"{rate_with_interval(k_scene, len(keys))}; the protocol solves none of these episodes")
    return TargetRow(target, goal, measured, None if not k_base else share >= KEPT_SHARE,
                     f"{100 * (share - KEPT_SHARE):+.0f} points of share" if k_base else "")


def chains_row(folder: Path) -> TargetRow:
    """Chains of instructions: average length >= 3.0 (a mean over rollouts, normal 95% interval)."""
    target, goal = "chains: tasks completed in a row", f">= {CHAIN_LENGTH:.1f} of 5"
    res = _results(folder)
    if res is None or "chains" not in res:
        return _not_run(target, goal, folder)
    chains = res["chains"]
    completed = np.array([r["completed"] for r in chains["rollouts"]], dtype=float)
    if completed.size == 0:
        return TargetRow(target, goal, "no chains rolled out", None)
    mean = float(completed.mean())
    half = 1.96 * float(completed.std(ddof=1)) / math.sqrt(completed.size) if completed.size > 1 else math.inf
    measured = (f"{mean:.2f} of {chains['length']} [{max(0.0, mean - half):.2f}, {min(chains['length'], mean + half):.2f}]"
                f" over {completed.size} chains")
    return TargetRow(target, goal, measured, mean >= CHAIN_LENGTH, f"{mean - CHAIN_LENGTH:+.2f}")


def main_job_row(folder: Path) -> TargetRow:
    """The Quick start's sim on seeds 0-9: >= 9 successes."""
    target, goal = "main job, seeds 0-9", f">= {MAIN_JOB_SUCCESSES} of 10"
    summaries = sorted(folder.glob("seed_*/summary.json"))
    if not summaries:
        return _not_run(target, goal, folder)
    k = sum(bool(json.loads(p.read_text()).get("success")) for p in summaries)
    n = len(summaries)
    need = math.ceil(MAIN_JOB_SUCCESSES * n / 10)  # the same share where fewer seeds were run
    return TargetRow(target, goal, rate_with_interval(k, n), k >= need, f"{k - need:+d} episodes")


def steer_rows(folder: Path) -> list[TargetRow]:
    """Forcing each skill makes the arm do it in >= 90% of the forks: overall and the weakest skill."""
    goal = f">= {STEERABLE:.0%} of forks"
    res = _results(folder)
    if res is None or "steer" not in res:
        return [_not_run("steering: every skill", goal, folder)]
    steer = res["steer"]
    per_skill = steer["per_skill"]
    weakest = min(per_skill, key=lambda s: per_skill[s]["rate"])
    overall = steer["overall"]
    w = per_skill[weakest]
    return [TargetRow("steering: all forks", goal, rate_with_interval(overall["steered"], overall["branches"]),
                      overall["rate"] >= STEERABLE, _points(overall["rate"], STEERABLE)),
            TargetRow(f"steering: weakest skill ({weakest})", goal, rate_with_interval(w["steered"], w["branches"]),
                      all(v["rate"] >= STEERABLE for v in per_skill.values()), _points(w["rate"], STEERABLE))]


def baseline_rows(protocol: dict[str, Any] | None, lcdp: Path | None, dp: Path | None) -> list[TargetRow]:
    """sdp at least level with lcdp, and above dp (McNemar p < 0.05), on the protocol's episodes."""
    rows = []
    for name, folder, goal in (("lcdp", lcdp, "sdp >= lcdp"), ("dp", dp, "sdp > dp, p < 0.05")):
        if folder is None:
            continue
        target = f"against {name} on the protocol"
        res = _results(folder)
        if res is None or protocol is None:
            rows.append(_not_run(target, goal, folder if res is None else Path("the protocol")))
            continue
        a, b = episode_outcomes(protocol), episode_outcomes(res)
        if a.keys() != b.keys():
            rows.append(TargetRow(target, goal, "not the same episodes", None))
            continue
        c = paired_counts(a, b)
        met = c.a >= c.b if name == "lcdp" else c.a > c.b and c.mcnemar_p < 0.05
        rows.append(TargetRow(target, goal, f"{c.a} against {c.b} of {c.episodes}, McNemar {_p(c.mcnemar_p)}",
                              met, f"{c.a - c.b:+d} episodes"))
    return rows


SCENES = ("protocol", "protocol_103-105", *UNSEEN_SCENES, *KEPT_SCENES, "chains", "main_job", "steer")


def scene_folders(suite: Path | None, scenes: list[str]) -> dict[str, Path]:
    """Each scene's folder: SUITE/NAME (scripts/evaluate_suite.sh's layout), or where a
    ``NAME=DIR`` of ``scenes`` puts it; ValueError on an unknown scene or a missing suite."""
    if suite is not None and not suite.is_dir():
        raise FileNotFoundError(f"{suite} is not a folder: give the OUT of scripts/evaluate_suite.sh")
    given: dict[str, Path] = {}
    for spec in scenes:
        name, sep, folder = spec.partition("=")
        if not sep or name not in SCENES:
            raise ValueError(f"--scene {spec!r}: give NAME=DIR with NAME one of {', '.join(SCENES)}")
        given[name] = Path(folder)
    if suite is None and len(given) < len(SCENES):
        missing = [s for s in SCENES if s not in given]
        raise ValueError(f"no suite folder, and no --scene for {', '.join(missing)}")
    return {name: given.get(name, suite / name if suite else Path(name)) for name in SCENES}


def suite_targets(folders: dict[str, Path], lcdp: Path | None = None, dp: Path | None = None) -> list[TargetRow]:
    """Every target's row, from the scenes' folders (:func:`scene_folders`)."""
    base = _results(folders["protocol"])
    rows = [*protocol_rows(folders["protocol"], "seeds 100-102"),
            *protocol_rows(folders["protocol_103-105"], "seeds 103-105"), *baseline_rows(base, lcdp, dp)]
    rows += [unseen_row(folders[name], what) for name, what in UNSEEN_SCENES.items()]
    rows += [kept_share_row(base, folders[name], what) for name, what in KEPT_SCENES.items()]
    return rows + [chains_row(folders["chains"]), main_job_row(folders["main_job"]), *steer_rows(folders["steer"])]


def targets_markdown(rows: list[TargetRow]) -> str:
    verdict = {True: "met", False: "**missed**", None: "-"}
    met = sum(r.met is True for r in rows)
    judged = sum(r.met is not None for r in rows)
    table = markdown_table(["target", "goal", "measured (95% interval)", "", "margin"],
                           [[r.target, r.goal, r.measured, verdict[r.met], r.margin] for r in rows])
    return f"{met} of {judged} targets evaluated are met ({len(rows) - judged} not evaluated).\n\n{table}"


def _run(args: argparse.Namespace) -> int:
    folders = scene_folders(Path(args.suite) if args.suite else None, args.scene)
    text = targets_markdown(suite_targets(folders, lcdp=Path(args.lcdp) if args.lcdp else None,
                                          dp=Path(args.dp) if args.dp else None))
    return print_report(text, args.out)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("targets",
                              description="One Markdown table of the targets read off the folder "
                                          "scripts/evaluate_suite.sh wrote: each measured with its 95%% interval, "
                                          "met or missed, and by how much.")
    p.add_argument("suite", metavar="DIR", nargs="?", help="the suite's folder (OUT of scripts/evaluate_suite.sh)")
    p.add_argument("--scene", metavar="NAME=DIR", action="append", default=[],
                   help=f"a scene's evaluation elsewhere than DIR/NAME (NAME: {', '.join(SCENES)}); repeatable")
    p.add_argument("--lcdp", metavar="DIR", help="lcdp's protocol evaluation (same episodes): sdp must be level")
    p.add_argument("--dp", metavar="DIR", help="dp's protocol evaluation: sdp must be well above it")
    p.add_argument("--out", metavar="FILE", help="also write the table to FILE")
    p.set_defaults(run=_run)
