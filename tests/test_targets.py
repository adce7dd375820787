"""sdp-drake targets: each target judged by its own arithmetic on hand-made evaluation folders
(shares, means and binomial tails worked out here by hand), and nothing unevaluated counted as met."""

import json
from pathlib import Path

from sdp_drake.cli import main
from sdp_drake.targets import scene_folders, suite_targets, targets_markdown


def _eval(folder: Path, outcomes: dict[str, list[bool]], long_horizon: tuple[str, ...] = (), **extra) -> Path:
    """An `sdp-drake eval` folder: per task, one episode per index on seed 100."""
    tasks = {t: {"long_horizon": t in long_horizon,
                 "success_rate": {"per_seed": {"100": sum(s) / len(s)}},
                 "episodes": [{"task": t, "seed": 100, "index": i, "success": ok} for i, ok in enumerate(s)]}
             for t, s in outcomes.items()}
    episodes = len(next(iter(outcomes.values()))) if outcomes else 0
    folder.mkdir(parents=True)
    (folder / "results.json").write_text(json.dumps(
        {"tasks": tasks, "errors": [], "config": {"episodes": episodes, "seeds": [100]}, **extra}))
    return folder


def _rows(suite: Path, **kw) -> dict[str, object]:
    return {r.target: r for r in suite_targets(scene_folders(suite, []), **kw)}


def test_protocol_rates_are_met_at_the_goal_and_missed_below_it(tmp_path: Path) -> None:
    # 9 of 10 single-step (exactly 90%) and 4 of 5 long-horizon (exactly 80%): both met
    _eval(tmp_path / "protocol", {"pick_block": [True] * 9 + [False], "stack_blocks": [True] * 4 + [False]},
          long_horizon=("stack_blocks",))
    # 8 of 10 and 3 of 5: missed by 10 and 20 points
    _eval(tmp_path / "protocol_103-105", {"pick_block": [True] * 8 + [False] * 2, "stack_blocks": [True] * 3 + [False] * 2},
          long_horizon=("stack_blocks",))
    rows = _rows(tmp_path)
    assert rows["single-step, seeds 100-102"].met and rows["long-horizon, seeds 100-102"].met
    assert rows["single-step, seeds 100-102"].measured.startswith("9/10 = 90.0%")
    assert rows["single-step, seeds 103-105"].met is False and rows["single-step, seeds 103-105"].margin == "-10.0 points"
    assert rows["long-horizon, seeds 103-105"].margin == "-20.0 points"


def test_a_changed_scene_is_judged_on_the_protocols_episodes_only(tmp_path: Path) -> None:
    _eval(tmp_path / "protocol", {"pick_block": [True] * 10, "open_drawer": [False] * 10})
    # the scene has the block task only: 9 of the protocol's 10 kept (90%, met); 8 (80%) missed
    _eval(tmp_path / "distractors", {"pick_block": [True] * 9 + [False]})
    _eval(tmp_path / "camera", {"pick_block": [True] * 8 + [False] * 2})
    rows = _rows(tmp_path)
    assert rows["two distractors"].met is True and "90% kept" in rows["two distractors"].measured
    # two episodes only the protocol solves: exact two-sided p = 2 * 0.5**2 = 0.5
    assert rows["static camera moved and tilted"].met is False and "p = 0.50" in rows["static camera moved and tilted"].measured
    assert rows["held-out phrasings"].met is None  # not evaluated: neither met nor missed
    assert rows["long-horizon, seeds 100-102"].met is None  # the protocol ran no long-horizon task


def test_unseen_objects_need_seventy_percent_of_their_episodes(tmp_path: Path) -> None:
    _eval(tmp_path / "unseen", {"pick_block": [True] * 7 + [False] * 3})
    _eval(tmp_path / "unseen_shape", {"pick_block": [True] * 6 + [False] * 4})
    rows = _rows(tmp_path)
    assert rows["unseen object: purple block"].met is True
    assert rows["unseen object: orange cylinder"].met is False and rows["unseen object: orange cylinder"].margin == "-10.0 points"


def test_chain_length_is_the_mean_over_rollouts_with_a_normal_interval(tmp_path: Path) -> None:
    rollouts = [{"completed": c} for c in (1, 2, 3, 4, 5)]
    _eval(tmp_path / "chains", {}, chains={"length": 5, "rollouts": rollouts})
    row = _rows(tmp_path)["chains: tasks completed in a row"]
    # mean 3, sample std sqrt(2.5): half width 1.96 * 1.5811 / sqrt(5) = 1.386
    assert row.met is True and row.measured == "3.00 of 5 [1.61, 4.39] over 5 chains"


def test_main_job_and_steering(tmp_path: Path) -> None:
    for seed in range(10):
        (tmp_path / "main_job" / f"seed_{seed}").mkdir(parents=True)
        (tmp_path / "main_job" / f"seed_{seed}" / "summary.json").write_text(json.dumps({"success": seed != 3}))
    skills = {"move up": (19, 20), "roll": (17, 20)}
    _eval(tmp_path / "steer", {}, steer={
        "per_skill": {s: {"steered": k, "branches": n, "rate": k / n} for s, (k, n) in skills.items()},
        "overall": {"steered": 36, "branches": 40, "rate": 0.9}})
    rows = _rows(tmp_path)
    assert rows["main job, seeds 0-9"].met is True and rows["main job, seeds 0-9"].measured.startswith("9/10")
    assert rows["steering: all forks"].met is True
    weakest = rows["steering: weakest skill (roll)"]
    assert weakest.met is False and weakest.margin == "-5.0 points"


def test_baselines_are_paired_on_the_same_episodes(tmp_path: Path) -> None:
    _eval(tmp_path / "protocol", {"pick_block": [True] * 8 + [False] * 2})
    lcdp = _eval(tmp_path / "lcdp", {"pick_block": [True] * 8 + [False] * 2})
    dp = _eval(tmp_path / "dp", {"pick_block": [False] * 10})
    rows = _rows(tmp_path, lcdp=lcdp, dp=dp)
    assert rows["against lcdp on the protocol"].met is True  # level is enough
    # 8 episodes only sdp solves: p = 2 * 0.5**8 < 0.01
    assert rows["against dp on the protocol"].met is True and "p < 0.01" in rows["against dp on the protocol"].measured


def test_an_empty_suite_meets_nothing(tmp_path: Path) -> None:
    rows = suite_targets(scene_folders(tmp_path, []))
    assert all(r.met is None for r in rows)
    assert targets_markdown(rows).startswith(f"0 of 0 targets evaluated are met ({len(rows)} not evaluated)")


def test_scenes_elsewhere_and_bad_input(tmp_path: Path, capsys) -> None:
    _eval(tmp_path / "elsewhere", {"pick_block": [True] * 10})
    out = tmp_path / "targets.md"
    assert main(["targets", str(tmp_path), "--scene", f"unseen={tmp_path / 'elsewhere'}", "--out", str(out)]) == 0
    assert "| unseen object: purple block | >= 70% | 10/10 = 100.0%" in out.read_text()
    assert main(["targets", "--scene", "nowhere=x"]) == 2
    assert main(["targets", "--scene", "protocol=x"]) == 2  # no suite: every scene must be given
    assert main(["targets", str(tmp_path / "missing")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 3 and all(line.startswith("sdp-drake targets: error: ") for line in err)
