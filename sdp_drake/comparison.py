"""Side-by-side tables of several evaluations (`sdp-drake eval` output folders), as in the
paper's tables: success per task, mean ± std over seeds, one column per policy, with the
single-step and long-horizon averages the targets are stated on. Where the evaluations hold
per-episode records of the same episodes, a second table pairs each with the first column.
A column may be one evaluation run in parts over its tasks, given as DIR+DIR+...

`sdp-drake compare results/sdp results/lcdp results/dp [--out FILE]`
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from sdp_drake.analysis import format_mean_std, markdown_table, print_report
from sdp_drake.stats import mcnemar_exact_p, rate_with_interval


def load_results(folder: str | Path) -> dict[str, Any]:
    path = Path(folder) / "results.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: give folders written by `sdp-drake eval`")
    return json.loads(path.read_text())


def merge_results(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One evaluation from parts run separately over disjoint tasks (for instance in two
    sessions): the parts' tasks and errors together. Every setting but the tasks and the worker
    count must be the same, or the parts are not one protocol's. A setting recorded as None (its
    default) matches one a part does not record (run before the setting existed)."""
    def settings(res: dict[str, Any]) -> dict[str, Any]:
        return {k: v for k, v in res["config"].items() if k not in ("tasks", "workers") and v is not None}

    first = parts[0]
    if any(settings(p) != settings(first) for p in parts[1:]):
        raise ValueError("the parts differ in a setting other than their tasks: not one evaluation")
    tasks: dict[str, Any] = {}
    for part in parts:
        if shared := tasks.keys() & part["tasks"].keys():
            raise ValueError(f"task(s) {sorted(shared)} in more than one part")
        tasks |= part["tasks"]
    return {"config": {**first["config"], "tasks": list(tasks)}, "tasks": tasks,
            "errors": [e for p in parts for e in p.get("errors", [])]}


def column_parts(spec: str) -> list[str]:
    """The folders of a column: DIR, or each of DIR+DIR+... (unless that is itself a folder)."""
    return [spec] if Path(spec).is_dir() else spec.split("+")


def load_column(spec: str) -> dict[str, Any]:
    """A folder's results, or those of DIR+DIR+... merged (`merge_results`)."""
    parts = column_parts(spec)
    return load_results(parts[0]) if len(parts) == 1 else merge_results([load_results(p) for p in parts])


def group_rates(res: dict[str, Any], long_horizon: bool | None) -> dict[str, float]:
    """Per seed, the mean success over the tasks of a group (None: all tasks)."""
    tasks = [e for e in res["tasks"].values() if long_horizon is None or e["long_horizon"] == long_horizon]
    if not tasks:
        return {}
    seeds = tasks[0]["success_rate"]["per_seed"].keys()
    return {s: float(np.mean([e["success_rate"]["per_seed"][s] for e in tasks])) for s in seeds}


def comparison_markdown(results: dict[str, dict[str, Any]]) -> str:
    """One table: rows are tasks (then the group averages), columns the named evaluations."""
    names = list(results)
    configs = [r["config"] for r in results.values()]
    if len({(tuple(c["seeds"]), c["episodes"]) for c in configs}) != 1:
        raise ValueError("the evaluations used different seeds or episode counts: not comparable")
    tasks = list(dict.fromkeys(t for r in results.values() for t in r["tasks"]))
    rows = []
    for task in tasks:
        lh = any(r["tasks"].get(task, {}).get("long_horizon") for r in results.values())
        cells = [format_mean_std(list(r["tasks"][task]["success_rate"]["per_seed"].values()))
                 if task in r["tasks"] else "-" for r in results.values()]
        rows.append([f"{task} (long-horizon)" if lh else task, *cells])
    for label, group in (("single-step average", False), ("long-horizon average", True), ("average", None)):
        cells = []
        for r in results.values():
            per_seed = group_rates(r, group)
            cells.append(f"**{format_mean_std(list(per_seed.values()))}**" if per_seed else "-")
        rows.append([f"**{label}**", *cells])
    for label, group in (("single-step episodes", False), ("long-horizon episodes", True), ("all episodes", None)):
        cells = [rate_with_interval(*group_counts(r, group, c["episodes"])) for r, c in zip(results.values(), configs)]
        rows.append([f"{label}: successes, 95% interval", *cells])
    if any("skill_analysis" in r for r in results.values()):  # eval --skill-analysis: the router against the expert
        for label, key, fmt in (("router skills: agreement with the expert (%)", "agreement", "{:.1f}"),
                                ("router skills: NMI with the expert", "nmi", "{:.3f}")):
            cells = []
            for r in results.values():
                value = r.get("skill_analysis", {}).get(key, math.nan)
                cells.append("-" if math.isnan(value) else fmt.format(100 * value if key == "agreement" else value))
            rows.append([label, *cells])
    c = configs[0]
    head = (f"Success rate (%), mean ± std over seeds {c['seeds']}, {c['episodes']} episodes per task and seed "
            f"({c['episodes'] * len(c['seeds'])} per task); the last rows pool the episodes, with 95% Wilson "
            "intervals.")
    return (head + "\n\n" + markdown_table(["Task", *names], rows) + paired_markdown(results)
            + steer_paired_markdown(results))


def group_counts(res: dict[str, Any], long_horizon: bool | None, episodes: int) -> tuple[int, int]:
    """(successes, episodes) pooled over the tasks of a group (None: all tasks)."""
    k = n = 0
    for e in res["tasks"].values():
        if long_horizon is None or e["long_horizon"] == long_horizon:
            for rate in e["success_rate"]["per_seed"].values():
                k += round(rate * episodes)
                n += episodes
    return k, n


def episode_outcomes(res: dict[str, Any]) -> dict[tuple[str, int, int], bool]:
    """Success per (task, seed, episode index), from the per-episode records (empty if none)."""
    return {(t, e["seed"], e["index"]): bool(e["success"]) for t, v in res["tasks"].items() for e in v.get("episodes", [])}


@dataclass(frozen=True)
class PairedCounts:
    """Two evaluations on the same episodes: each one's successes, those solved by both, by one only."""
    episodes: int
    a: int
    b: int
    both: int
    only_a: int
    only_b: int

    @property
    def mcnemar_p(self) -> float:
        """Exact McNemar p on the episodes only one solves."""
        return mcnemar_exact_p(self.only_a, self.only_b)


def paired_counts(a: dict[Any, bool], b: dict[Any, bool], keys: Iterable[Any] | None = None) -> PairedCounts:
    """:class:`PairedCounts` of two outcome maps (:func:`episode_outcomes`) over ``keys``
    (default: every key of ``a``, which ``b`` must have too)."""
    keys = list(a if keys is None else keys)
    return PairedCounts(len(keys), sum(a[k] for k in keys), sum(b[k] for k in keys),
                        sum(a[k] and b[k] for k in keys), sum(a[k] and not b[k] for k in keys),
                        sum(b[k] and not a[k] for k in keys))


def paired_markdown(results: dict[str, dict[str, Any]]) -> str:
    """Each evaluation against the first on the same episodes: successes, episodes solved by
    both or by one only, and the exact McNemar p; "" unless all have the same episode records."""
    outcomes = {name: episode_outcomes(r) for name, r in results.items()}
    first, *others = outcomes
    keys = outcomes[first].keys()
    if not others or not keys or any(o.keys() != keys for o in outcomes.values()):
        return ""
    a = outcomes[first]
    rows = []
    for name in others:
        c = paired_counts(a, outcomes[name])
        rows.append([name, f"{c.a} / {c.episodes}", f"{c.b} / {c.episodes}", str(c.both), str(c.only_a),
                     str(c.only_b), f"{c.mcnemar_p:.2f}"])
    head = f"Paired with {first} on the same {len(keys)} episodes (exact McNemar test on the episodes only one solves)."
    return "\n\n" + head + "\n\n" + markdown_table(
        ["", f"{first} successes", "its successes", "both", f"{first} only", "it only", "p"], rows)


def steer_outcomes(res: dict[str, Any]) -> dict[tuple[str, int, int, int, str], bool]:
    """Steered or not per branch of `eval --steer`: (task, seed, episode index, branch's place in
    the episode, forced skill). Every policy's episode is forked at the same fractions of its own
    free rollout, skill by skill in the same order, so the places pair branches across policies."""
    return {(e["task"], e["seed"], e["index"], j, b["forced_name"]): bool(b["steered"])
            for e in res.get("steer", {}).get("episodes", []) for j, b in enumerate(e["branches"])}


def steer_paired_markdown(results: dict[str, dict[str, Any]]) -> str:
    """Branches steered per forced skill in each evaluation, and overall paired with the first
    (exact McNemar p); "" unless all forked the same branches."""
    outcomes = {name: steer_outcomes(r) for name, r in results.items()}
    first, *others = outcomes
    keys = list(outcomes[first])
    if not others or not keys or any(o.keys() != set(keys) for o in outcomes.values()):
        return ""
    rows = []
    for skill in dict.fromkeys(k[-1] for k in keys):
        of_skill = [k for k in keys if k[-1] == skill]
        rows.append([skill, *(rate_with_interval(sum(o[k] for k in of_skill), len(of_skill)) for o in outcomes.values())])
    rows.append(["**all skills**", *(f"**{rate_with_interval(sum(o.values()), len(keys))}**" for o in outcomes.values())])
    paired = [paired_counts(outcomes[first], outcomes[name], keys) for name in others]
    rows.append([f"paired with {first}: only {first} / only it, McNemar p", "",
                 *(f"{c.only_a} / {c.only_b}, p = {c.mcnemar_p:.2g}" for c in paired)])
    head = (f"Forced skills (`eval --steer`): branches steered, 95% Wilson intervals; each branch paired with "
            f"{first}'s at the same place of the same episode.")
    return "\n\n" + head + "\n\n" + markdown_table(["forced skill", *outcomes], rows)


def only_tasks(res: dict[str, Any], tasks: list[str], name: str) -> dict[str, Any]:
    """``res`` restricted to ``tasks`` (e.g. the protocol's block tasks, against a scene that
    has only those); ValueError naming the column that lacks one."""
    if missing := [t for t in tasks if t not in res["tasks"]]:
        raise ValueError(f"{name} has no results for {', '.join(missing)}")
    # the pooled skill analysis is over every task's ticks: not this subset's
    return {k: v for k, v in res.items() if k != "skill_analysis"} | {"tasks": {t: res["tasks"][t] for t in tasks}}


def _run(args: argparse.Namespace) -> int:
    names = [Path(column_parts(d)[0]).name for d in args.folders]
    if dup := sorted({n for n in names if names.count(n) > 1}):
        raise ValueError(f"columns are named after their folders, and {dup} name more than one: "
                         "copy a folder under another name")
    results = {name: load_column(d) for name, d in zip(names, args.folders)}
    if args.tasks:
        results = {name: only_tasks(r, args.tasks, name) for name, r in results.items()}
    text = comparison_markdown(results)
    return print_report(text, args.out)


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("compare",
                              description="One Markdown table of several `sdp-drake eval` output folders "
                                          "(column names: the folder names). DIR+DIR+... is one evaluation run in parts "
                                          "over disjoint tasks, named after its first folder.")
    p.add_argument("folders", nargs="+", metavar="DIR")
    p.add_argument("--out", metavar="FILE", help="also write the table to FILE")
    p.add_argument("--tasks", nargs="+", metavar="TASK", default=None,
                   help="compare on these tasks only (every column must have them): e.g. the protocol's block "
                        "tasks against a scene evaluated on those alone, paired episode by episode")
    p.set_defaults(run=_run)
