"""scripts/evaluate_suite.sh end to end at its smallest sizes, with the scripted expert: every
scene's folder, the paired comparisons, the main job's count, and a rerun that redoes nothing."""

import json
import os
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SMALL = {"TASKS": "push_block", "BLOCK_TASKS": "push_block", "EPISODES": "1", "SEEDS": "100", "SEEDS_2": "103",
         "CHAINS": "1", "STEER": "0", "MAIN_SEEDS": "0", "WORKERS": "1"}


def _suite(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(REPO / "scripts" / "evaluate_suite.sh"), *args], capture_output=True,
                          text=True, timeout=900, env={**os.environ, **SMALL})


def test_the_suite_writes_every_scene_paired_with_the_protocol(tmp_path):
    out = tmp_path / "suite"
    proc = _suite("expert", str(out))
    assert proc.returncode == 0, proc.stderr[-3000:]
    scenes = ["protocol", "protocol_103-105", "phrasing", "unseen", "unseen_shape", "distractors", "camera", "chains"]
    for name in scenes:
        res = json.loads((out / name / "results.json").read_text())
        assert not res["errors"], (name, res["errors"])
    assert json.loads((out / "unseen_shape" / "results.json").read_text())["config"]["generalization"] == "unseen_shape"
    for g in ("phrasing", "unseen", "unseen_shape", "distractors", "camera"):
        assert "Paired with protocol on the same 1 episodes" in (out / f"comparison_{g}.md").read_text(), g
    summary = json.loads((out / "main_job" / "seed_0" / "summary.json").read_text())
    main_job = f"| main job, seeds 0-9 | >= 9 of 10 | {int(summary['success'])}/1 = "
    assert main_job in proc.stdout and main_job in (out / "targets.md").read_text()
    stamps = {p: p.stat().st_mtime_ns for p in out.rglob("results.json")}
    again = _suite("expert", str(out))  # everything is there: nothing is evaluated again
    assert again.returncode == 0 and {p: p.stat().st_mtime_ns for p in out.rglob("results.json")} == stamps
    (out / "main_job" / "seed_0" / "summary.json").unlink()  # a sim cut off after its recording
    assert _suite("expert", str(out)).returncode == 0
    assert json.loads((out / "main_job" / "seed_0" / "summary.json").read_text()) == summary


def test_the_suite_needs_a_checkpoint_and_a_folder():
    proc = _suite("expert")
    assert proc.returncode == 2 and "usage: bash scripts/evaluate_suite.sh CHECKPOINT OUT" in proc.stderr
