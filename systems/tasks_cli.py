"""``sdp-drake tasks``: list the tasks, their instructions and the skills their expert uses."""

from __future__ import annotations

import argparse
from typing import Any

from sdp_drake.systems.expert_plans import plan_skills
from sdp_drake.systems.tasks import load_task_file


def _run(args: argparse.Namespace) -> int:
    for spec in load_task_file().tasks:
        kind = "long-horizon" if spec.long_horizon else "single-step"
        print(f"{spec.name}  ({kind}; time limit {spec.time_limit:g} s)")
        for text in spec.instructions:
            print(f"    - {text}")
        print(f"    skills: {', '.join(plan_skills(spec.expert))}")
    return 0


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("tasks")
    p.set_defaults(run=_run)
