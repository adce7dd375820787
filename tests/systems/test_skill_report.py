"""`sdp-drake skill-report`: grasp time, the figures and report, and its input errors."""

import json

import numpy as np
import pytest

from sdp_drake.cli import main
from sdp_drake.skills import SKILLS
from sdp_drake.systems.skill_report import grasp_time

pytestmark = pytest.mark.filterwarnings("ignore::sdp_drake.systems.controller.ControllerWarning")


def test_grasp_time_is_the_first_close():
    close = SKILLS.index("close the gripper")
    t = np.arange(6) * 0.1
    assert grasp_time(t, np.array([4, 6, close, close, 3, close])) == pytest.approx(0.2)
    assert grasp_time(t, np.array([4, 6, 6, -1, -1, -1])) is None


def test_report_files_and_numbers(tiny_checkpoint, tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["skill-report", "--checkpoint", str(tiny_checkpoint), "--instruction", "pick up the red block",
                 "--time-limit", "1.5", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    for name in ("timeline.png", "router_scores.png", "override.png", "prompts.png"):
        assert (out / name).stat().st_size > 1000
    assert report["task"] == "pick_block" and report["forced"] == "move up"
    assert 0.0 <= report["agreement"] <= 1.0 and 0.0 <= report["nmi"] <= 1.0
    # no grasp within 1.5 s: the skill is forced half-way through the free rollout
    assert report["grasp_time_s"] is None and report["forced_at_s"] == pytest.approx(report["duration_s"] / 2)
    # the random tiny policy's actions depend on the forced skill (its skill FFN weights are not 0)
    sens = report["skill_sensitivity_at_force"]
    assert list(sens) == list(SKILLS) and sens[SKILLS[0]] == 0.0 and max(sens.values()) > 1e-3


def test_report_input_errors(tiny_checkpoint, tmp_path):
    assert main(["skill-report", "--checkpoint", str(tiny_checkpoint), "--instruction", "dance", "--out",
                 str(tmp_path / "a")]) == 2
    assert main(["skill-report", "--checkpoint", str(tiny_checkpoint), "--force", "jump", "--out",
                 str(tmp_path / "b")]) == 2
