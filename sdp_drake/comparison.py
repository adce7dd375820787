"""Side-by-side tables of several evaluations (`sdp-drake eval` output folders), as in the
paper's tables: success per task, mean ± std over seeds, one column per policy, with the
single-step and long-horizon averages the targets are stated on.

`sdp-drake compare results/sdp results/lcdp results/dp [--out FILE]`
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from sdp_drake.analysis import format_mean_std, markdown_table


def load_results(folder: str | Path) -> dict[str, Any]:
    path = Path(folder) / "results.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: give folders written by `sdp-drake eval`")
    return json.loads(path.read_text())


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
    c = configs[0]
    head = (f"Success rate (%), mean ± std over seeds {c['seeds']}, {c['episodes']} episodes per task and seed "
            f"({c['episodes'] * len(c['seeds'])} per task).")
    return head + "\n\n" + markdown_table(["Task", *names], rows)


def _run(args: argparse.Namespace) -> int:
    results = {Path(d).name: load_results(d) for d in args.folders}
    text = comparison_markdown(results)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(text)
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("compare", help="one table of several `sdp-drake eval` results",
                              description="One Markdown table of several `sdp-drake eval` output folders "
                                          "(column names: the folder names).")
    p.add_argument("folders", nargs="+", metavar="DIR")
    p.add_argument("--out", metavar="FILE", help="also write the table to FILE")
    p.set_defaults(run=_run)
