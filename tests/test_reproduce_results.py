"""scripts/reproduce_results.sh's order of work, run with a stand-in ``sdp-drake`` on PATH that
logs each command (and writes the results.json an evaluation would): what it trains, evaluates
and steers for which config, and that a second run skips the evaluations that are done."""

import os
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAND_IN = """#!/usr/bin/env bash
echo "$*" >> "$SDP_DRAKE_LOG"
if [ "$1" = eval ]; then
  while [ $# -gt 0 ]; do [ "$1" = --out ] && mkdir -p "$2" && echo '{}' > "$2/results.json"; shift; done
fi
"""


def _run(tmp_path: Path, configs: str, steer: str) -> list[list[str]]:
    bin_dir, log = tmp_path / "bin", tmp_path / "commands.log"
    bin_dir.mkdir(exist_ok=True)
    (bin_dir / "sdp-drake").write_text(STAND_IN)
    (bin_dir / "sdp-drake").chmod(0o755)
    log.unlink(missing_ok=True)
    env = dict(os.environ, PATH=f"{bin_dir}:{os.environ['PATH']}", SDP_DRAKE_LOG=str(log), CONFIGS=configs,
               STEER=steer, SUITE="0", OUT=str(tmp_path / "out"))
    subprocess.run(["bash", "scripts/reproduce_results.sh"], cwd=ROOT, env=env, check=True, capture_output=True)
    return [line.split() for line in log.read_text().splitlines()]


def test_each_config_is_trained_evaluated_and_only_a_router_steered(tmp_path):
    commands = _run(tmp_path, "ablation/prior ablation/skill", steer="3")
    verbs = [c[0] for c in commands]
    assert verbs.count("collect") == 4 and verbs[-1] == "compare"  # the four recipes both rows train on
    trained = [c[c.index("--config") + 1] for c in commands if c[0] == "train"]
    assert trained == ["configs/train/ablation/prior.yaml", "configs/train/ablation/skill.yaml"]
    outs = [c[c.index("--out") + 1] for c in commands if c[0] == "eval"]
    out = tmp_path / "out"
    assert outs == [str(out / "prior" / "protocol"), str(out / "skill" / "protocol"), str(out / "skill" / "steer")]
    steer = next(c for c in commands if c[0] == "eval" and "--steer" in c)
    assert steer[steer.index("--steer") + 1] == "3" and "runs/ablation/skill/policy.safetensors" in steer

    again = _run(tmp_path, "ablation/prior ablation/skill", steer="3")  # every evaluation is there already
    assert [c[0] for c in again if c[0] == "eval"] == []
    assert [c[0] for c in _run(tmp_path, "ablation/skill", steer="0") if c[0] == "eval"] == []
