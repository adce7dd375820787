"""`sdp-drake compare`: the side-by-side table against hand-computed means and stds."""

import json

import pytest

from sdp_drake.cli import main
from sdp_drake.comparison import (
    comparison_markdown,
    episode_outcomes,
    group_rates,
    mcnemar_exact_p,
    merge_results,
    paired_counts,
    steer_paired_markdown,
)


def _results(rates: dict[str, tuple[bool, list[float]]], seeds=(100, 101), episodes=4) -> dict:
    return {"config": {"seeds": list(seeds), "episodes": episodes},
            "tasks": {t: {"long_horizon": lh, "success_rate": {"per_seed": {str(s): r for s, r in zip(seeds, per)}}}
                      for t, (lh, per) in rates.items()}}


A = _results({"pick": (False, [1.0, 0.5]), "push": (False, [0.5, 0.5]), "two_in_bin": (True, [0.0, 0.5])})
B = _results({"pick": (False, [0.25, 0.25]), "push": (False, [0.0, 0.5]), "two_in_bin": (True, [0.0, 0.0])})


def test_group_rates_average_tasks_per_seed():
    assert group_rates(A, False) == {"100": 0.75, "101": 0.5}
    assert group_rates(A, True) == {"100": 0.0, "101": 0.5}
    assert group_rates(A, None) == pytest.approx({"100": 0.5, "101": 0.5})


def test_table_rows_and_columns(tmp_path, capsys):
    text = comparison_markdown({"sdp": A, "dp": B})
    lines = text.splitlines()
    assert "| Task | sdp | dp |" in lines
    # sample std over the two seeds: pick (1.0, 0.5) -> 75.0 ± 0.25 * sqrt(2) = 35.4
    assert "| pick | 75.0 ± 35.4 | 25.0 ± 0.0 |" in lines
    assert "| two_in_bin (long-horizon) | 25.0 ± 35.4 | 0.0 ± 0.0 |" in lines
    # per seed, single-step tasks: sdp (0.75, 0.5), dp (0.125, 0.375)
    assert "| **single-step average** | **62.5 ± 17.7** | **25.0 ± 17.7** |" in lines
    assert "8 per task" in lines[0]
    for name, res in (("sdp", A), ("dp", B)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(res))
    assert main(["compare", str(tmp_path / "sdp"), str(tmp_path / "dp"), "--out", str(tmp_path / "t.md")]) == 0
    assert (tmp_path / "t.md").read_text().strip() == text.strip()
    assert main(["compare", str(tmp_path / "nothing")]) == 2
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "sdp").mkdir()
    (tmp_path / "other" / "sdp" / "results.json").write_text(json.dumps(B))
    # two columns of one name would overwrite each other: refused
    assert main(["compare", str(tmp_path / "sdp"), str(tmp_path / "other" / "sdp")]) == 2


def test_different_protocols_are_refused():
    with pytest.raises(ValueError, match="not comparable"):
        comparison_markdown({"a": A, "b": _results({"pick": (False, [1.0])}, seeds=(100,))})


def _with_episodes(res: dict, outcomes: list[bool]) -> dict:
    """``res`` with per-episode records: outcomes in order over its tasks, seeds and episodes."""
    it = iter(outcomes)
    for task, v in res["tasks"].items():
        v["episodes"] = [{"task": task, "seed": s, "index": i, "success": next(it)}
                         for s in res["config"]["seeds"] for i in range(res["config"]["episodes"])]
    return res


def test_exact_mcnemar_p_is_the_binomial_tail():
    assert mcnemar_exact_p(0, 5) == pytest.approx(2 / 32)        # 2 * P(X <= 0), X ~ B(5, 1/2)
    assert mcnemar_exact_p(6, 1) == pytest.approx(2 * 8 / 128)   # 2 * P(X <= 1), X ~ B(7, 1/2)
    assert mcnemar_exact_p(3, 3) == 1.0 and mcnemar_exact_p(0, 0) == 1.0


def test_paired_table_counts_the_episodes_each_solves():
    n = 3 * 2 * 4  # tasks x seeds x episodes
    a = _with_episodes(_results({"pick": (False, [0, 0]), "push": (False, [0, 0]), "two": (True, [0, 0])}),
                       [True] * 10 + [False] * 14)
    b = _with_episodes(_results({"pick": (False, [0, 0]), "push": (False, [0, 0]), "two": (True, [0, 0])}),
                       [True] * 4 + [False] * 6 + [True] * 2 + [False] * 12)
    assert len(episode_outcomes(a)) == n
    lines = comparison_markdown({"sdp": a, "lcdp": b}).splitlines()
    assert f"Paired with sdp on the same {n} episodes (exact McNemar test on the episodes only one solves)." in lines
    # both 4, sdp only 6, lcdp only 2: p = 2 * P(X <= 2), X ~ B(8, 1/2) = 2 * 37 / 256
    assert f"| lcdp | 10 / {n} | 6 / {n} | 4 | 6 | 2 | {2 * 37 / 256:.2f} |" in lines
    # without per-episode records, or on other episodes, there is no paired table
    assert "Paired" not in comparison_markdown({"sdp": A, "dp": B})
    b["tasks"]["two"]["episodes"].pop()
    assert "Paired" not in comparison_markdown({"sdp": a, "lcdp": b})


def _part(res: dict, tasks: list[str]) -> dict:
    """``res`` as if evaluated over ``tasks`` only."""
    return {"config": {**res["config"], "tasks": tasks, "workers": 1},
            "tasks": {t: res["tasks"][t] for t in tasks}, "errors": []}


def test_an_evaluation_in_parts_compares_as_the_whole(tmp_path):
    whole = _with_episodes(_results({"pick": (False, [1.0, 0.5]), "push": (False, [0.5, 0.5]),
                                     "two": (True, [0.0, 0.5])}), [True, False] * 12)
    whole["config"] |= {"checkpoint": "c.safetensors", "denoise_steps": 16, "tasks": ["pick", "push", "two"]}
    other = _with_episodes(_results({"pick": (False, [0, 0]), "push": (False, [0, 0]), "two": (True, [0, 0])}),
                           [False] * 20 + [True] * 4)
    merged = merge_results([_part(whole, ["two"]), _part(whole, ["pick", "push"])])
    assert episode_outcomes(merged) == episode_outcomes(whole)
    assert group_rates(merged, None) == group_rates(whole, None)
    for name, res in (("whole", whole), ("a", _part(whole, ["pick"])), ("b", _part(whole, ["push", "two"])),
                      ("other", other)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(res))
    assert main(["compare", str(tmp_path / "whole"), str(tmp_path / "other"), "--out", str(tmp_path / "w.md")]) == 0
    assert main(["compare", f"{tmp_path / 'a'}+{tmp_path / 'b'}", str(tmp_path / "other"),
                 "--out", str(tmp_path / "p.md")]) == 0
    # the same table and paired counts, the column named after the first part's folder
    assert (tmp_path / "p.md").read_text() == (tmp_path / "w.md").read_text().replace("whole", "a")
    assert "| other | 12 / 24 | 4 / 24 |" in (tmp_path / "p.md").read_text()


def test_parts_of_different_evaluations_are_refused():
    whole = _results({"pick": (False, [1.0, 0.5]), "push": (False, [0.5, 0.5])})
    whole["config"]["checkpoint"] = "c.safetensors"
    with pytest.raises(ValueError, match=r"task\(s\) \['pick'\] in more than one part"):
        merge_results([_part(whole, ["pick"]), _part(whole, ["pick", "push"])])
    other_ckpt = _part(whole, ["push"])
    other_ckpt["config"]["checkpoint"] = "d.safetensors"
    with pytest.raises(ValueError, match="not one evaluation"):
        merge_results([_part(whole, ["pick"]), other_ckpt])
    other_seeds = _part(_results({"push": (False, [0.5])}, seeds=(100,)), ["push"])
    other_seeds["config"]["checkpoint"] = "c.safetensors"
    with pytest.raises(ValueError, match="not one evaluation"):
        merge_results([_part(whole, ["pick"]), other_seeds])
    # a sampler range given differs from the checkpoint's; a setting recorded as None (its
    # default) is the same as one an older part does not record
    ranged = _part(whole, ["push"])
    ranged["config"]["sigma_range"] = [0.05, 2.5]
    with pytest.raises(ValueError, match="not one evaluation"):
        merge_results([_part(whole, ["pick"]), ranged])
    ranged["config"]["sigma_range"] = None
    assert set(merge_results([_part(whole, ["pick"]), ranged])["tasks"]) == {"pick", "push"}


def test_a_subset_of_tasks_pairs_a_scene_with_the_protocol_on_its_episodes(tmp_path, capsys):
    protocol = _with_episodes(_results({"pick": (False, [0.5, 0.5]), "push": (False, [1.0, 1.0]),
                                        "two": (True, [0.0, 0.0])}), [True, False] * 4 + [True] * 8 + [False] * 8)
    scene = _with_episodes(_results({"pick": (False, [0.0, 0.5]), "push": (False, [0.5, 0.5])}),
                           [False] * 4 + [True, False] * 2 + [True, False] * 4)
    for name, res in (("protocol", protocol), ("scene", scene)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(res))
    assert main(["compare", str(tmp_path / "protocol"), str(tmp_path / "scene")]) == 0
    assert "Paired" not in capsys.readouterr().out  # other episodes: no pairing
    assert main(["compare", str(tmp_path / "protocol"), str(tmp_path / "scene"), "--tasks", "pick", "push"]) == 0
    lines = capsys.readouterr().out.splitlines()
    # pick: protocol T F T F | T F T F, scene F F F F | T F T F; push: protocol all 8, scene T F x4
    assert "Paired with protocol on the same 16 episodes (exact McNemar test on the episodes only one solves)." in lines
    assert f"| scene | 12 / 16 | 6 / 16 | 6 | 6 | 0 | {mcnemar_exact_p(6, 0):.2f} |" in lines
    assert not any(line.startswith("| two") for line in lines)
    assert main(["compare", str(tmp_path / "protocol"), str(tmp_path / "scene"), "--tasks", "two"]) == 2
    assert "scene has no results for two" in capsys.readouterr().err


def test_the_router_against_the_expert_is_a_row_where_any_column_has_it(tmp_path, capsys):
    with_skills = {**A, "skill_analysis": {"agreement": 0.8125, "nmi": 0.61234, "ticks": 160}}
    lines = comparison_markdown({"sdp": with_skills, "dp": B}).splitlines()
    assert "| router skills: agreement with the expert (%) | 81.2 | - |" in lines
    assert "| router skills: NMI with the expert | 0.612 | - |" in lines
    assert not any("router skills" in line for line in comparison_markdown({"sdp": A, "dp": B}).splitlines())
    for name, res in (("sdp", with_skills), ("dp", B)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(res))
    # on a subset of tasks the pooled figure is not that subset's: left out
    assert main(["compare", str(tmp_path / "sdp"), str(tmp_path / "dp"), "--tasks", "pick"]) == 0
    assert "router skills" not in capsys.readouterr().out


def test_paired_counts_by_hand():
    # episodes 0-5: a solves 0, 1, 2, 3; b solves 2, 3, 4: both 2, a only 2, b only 1
    a = {i: i < 4 for i in range(6)}
    b = {i: 2 <= i <= 4 for i in range(6)}
    c = paired_counts(a, b)
    assert (c.episodes, c.a, c.b, c.both, c.only_a, c.only_b) == (6, 4, 3, 2, 2, 1)
    assert c.mcnemar_p == pytest.approx(1.0)  # 3 discordant, split 2-1: two-sided exact p = 1
    # over a subset of the keys: episodes 3-5 only
    c = paired_counts(a, b, [3, 4, 5])
    assert (c.episodes, c.a, c.b, c.both, c.only_a, c.only_b) == (3, 1, 2, 1, 0, 1)


def _steer(steered: list[bool]) -> dict:
    """One episode forked at 2 moments x 2 skills, branches in that order."""
    names = ["move up", "yaw"] * 2
    return {"steer": {"episodes": [{"task": "pick", "seed": 100, "index": 0,
                                    "branches": [{"forced_name": n, "steered": s} for n, s in zip(names, steered)]}]}}


def test_steer_table_pairs_branches_by_place():
    # a steers move up at both moments; b steers yaw at both and move up at the second:
    # a only: the first move up; b only: both yaws
    text = steer_paired_markdown({"a": _steer([True, False, True, False]), "b": _steer([False, True, True, True])})
    assert "| move up | 2/2 = 100.0% [34.2, 100.0] | 1/2 = 50.0% [9.5, 90.5] |" in text
    assert "| yaw | 0/2 = 0.0% [0.0, 65.8] | 2/2 = 100.0% [34.2, 100.0] |" in text
    assert "| **all skills** | **2/4 = 50.0% [15.0, 85.0]** | **3/4 = 75.0% [30.1, 95.4]** |" in text
    assert "1 / 2, p = 1" in text  # 3 discordant branches split 1-2
    # not the same branches (a third moment), or no steering: no table
    longer = _steer([True] * 4)
    longer["steer"]["episodes"][0]["branches"].append({"forced_name": "yaw", "steered": True})
    assert steer_paired_markdown({"a": _steer([True] * 4), "b": longer}) == ""
    assert steer_paired_markdown({"a": A, "b": B}) == ""
