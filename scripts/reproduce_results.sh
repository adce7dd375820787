#!/usr/bin/env bash
# The results table from the project's own files: the data recipes a training config names
# (configs/data/), the training configs (configs/train/) and the evaluation protocol (21
# episodes per task on seeds 100-102), then the paired comparison of the runs.
#
#   bash scripts/reproduce_results.sh                        # sdp, lcdp and dp (configs/train/sdp.yaml's data)
#   CONFIGS="sdp_scratch" bash scripts/reproduce_results.sh  # any configs/train/NAME.yaml
#
# Every step skips what is done: collection skips finished files (the recipes' state files are
# committed under data/) and goes on with interrupted ones,
# training resumes from its last checkpoint, evaluations whose results.json exists are kept and
# interrupted ones go on with the episodes they finished (sdp-drake eval --resume).
# Each config is trained and then evaluated before the next starts; the first also on every
# scene of scripts/evaluate_suite.sh (SUITE=0: not). On 2 cores: about 50 min of training per
# config at 125 samples/s (results/current/sdp/protocol/train_log.json; the same machine kind has
# run it 4x slower) and 8 min of evaluation per config; docs/results.md "What an experiment costs".
set -euo pipefail
cd "$(dirname "$0")/.."
CONFIGS=${CONFIGS:-"sdp lcdp dp"}
SEEDS=${SEEDS:-"100 101 102"}
EPISODES=${EPISODES:-7}  # per task and seed
OUT=${OUT:-results/current}  # OUT/NAME/protocol for configs/train/NAME.yaml, the suite's scenes beside it
EVAL_ARGS=${EVAL_ARGS:-}  # more sdp-drake eval options, e.g. --skill-analysis (the router against the expert)
SUITE=${SUITE:-1}  # 1: scripts/evaluate_suite.sh for the first config, before the next is trained
COMPARISON=${COMPARISON:-$OUT/comparison.md}  # the paired table of every config, against the first
STEER=${STEER:-0}  # N > 0: configs with a router also force skills at N moments of each seed-100 episode (OUT/NAME/steer)

recipes=$(python - $CONFIGS <<'EOF'
import sys
from sdp_drake.policy.train_config import load_train_config
names = {r for c in sys.argv[1:] for r in load_train_config(f"configs/train/{c}.yaml")[0].recipes}
print(" ".join(sorted(names)))
EOF
)
for recipe in $recipes; do  # state files (no images): the committed ones are skipped, training renders them
  sdp-drake collect --recipe "$recipe" --out "data/$(basename "$recipe" .yaml)" --images none --workers 2 --no-progress
done

cols=()
for c in $CONFIGS; do
  if [ -f "runs/$c/train_state.pt" ]; then resume=--resume; else resume=; fi
  sdp-drake train --config "configs/train/$c.yaml" --out "runs/$c" --no-progress $resume
  name=${c##*/}
  [ -f "$OUT/$name/protocol/results.json" ] || sdp-drake eval --checkpoint "runs/$c/policy.safetensors" --tasks all \
    --episodes "$EPISODES" --seeds $SEEDS --workers 2 --no-progress --resume $EVAL_ARGS --out "$OUT/$name/protocol"
  if [ "$STEER" != 0 ] && [ ! -f "$OUT/$name/steer/results.json" ] && python - "configs/train/$c.yaml" <<'EOF'
import sys
from sdp_drake.policy.config import make_config
from sdp_drake.policy.train_config import load_train_config
config = load_train_config(sys.argv[1])[0]
sys.exit(0 if make_config(config.preset, config.variant).uses_skills else 1)  # only a router's skill can be forced
EOF
  then
    sdp-drake eval --checkpoint "runs/$c/policy.safetensors" --tasks all --episodes 1 --seeds 100 --steer "$STEER" \
      --workers 2 --no-progress --resume --out "$OUT/$name/steer"
  fi
  cols+=("$name")
  if [ "$SUITE" = 1 ] && [ "$c" = "${CONFIGS%% *}" ]; then  # every scene of the targets, for the first config
    bash scripts/evaluate_suite.sh "runs/$c/policy.safetensors" "$OUT/$name"  # its protocol is there already
  fi
done
# compare names each column after its folder, and every run's is "protocol": link each under its config's name
named=$(mktemp -d)
trap 'rm -rf "$named"' EXIT
for name in "${cols[@]}"; do ln -s "$(cd "$OUT/$name/protocol" && pwd)" "$named/$name"; done
sdp-drake compare "${cols[@]/#/$named/}" --out "$COMPARISON"
