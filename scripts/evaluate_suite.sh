#!/usr/bin/env bash
# Every evaluation the robust-policy targets name, for one checkpoint, into one folder:
#
#   bash scripts/evaluate_suite.sh CHECKPOINT OUT      # e.g. runs/sdp/policy.safetensors results/current/<name>
#
#   OUT/protocol            every task, 7 episodes per task and seed, seeds 100-102 (189 episodes;
#                           PROTOCOL=DIR: an evaluation of those already made)
#   OUT/protocol_103-105    the same on seeds 103-105
#   OUT/phrasing            the protocol's episodes, instructions in held-out wordings
#   OUT/{unseen,unseen_shape,distractors,camera}
#                           the block tasks' protocol episodes (84) with a purple block, an orange
#                           cylinder, two distractors, or the static camera moved
#   OUT/chains              10 chains of 5 instructions per seed, seeds 100-102
#   OUT/steer               every skill forced at 3 moments of one episode per task, seed 100
#   OUT/main_job/seed_S     the Quick start's sim, seeds 0-9
#   OUT/comparison_*.md     each scene against the protocol on the same episodes (paired)
#   OUT/targets.md          every target met or missed, and by how much (sdp-drake targets)
#
# Each step is skipped when its results exist, and an interrupted one keeps its finished episodes
# (sdp-drake eval --resume), so an interrupted suite goes on where it stopped.
# Smaller runs for a try: TASKS, BLOCK_TASKS, EPISODES, SEEDS, SEEDS_2, CHAINS, STEER (0: none)
# and MAIN_SEEDS override the sizes above.
# On 2 cores: about 3 hours for a policy that solves most episodes (failures run to the time limit).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ $# -ne 2 ]; then
  echo "usage: bash scripts/evaluate_suite.sh CHECKPOINT OUT" >&2
  exit 2
fi
CKPT=$1
OUT=$2
WORKERS=${WORKERS:-2}
TASKS=${TASKS:-all}
BLOCK_TASKS=${BLOCK_TASKS:-"pick_block block_in_bin push_block rotate_block"}  # whose block a scene can replace
EPISODES=${EPISODES:-7}
SEEDS=${SEEDS:-"100 101 102"}
SEEDS_2=${SEEDS_2:-"103 104 105"}
CHAINS=${CHAINS:-10}
STEER=${STEER:-3}
MAIN_SEEDS=${MAIN_SEEDS:-"0 1 2 3 4 5 6 7 8 9"}
run_eval() {  # NAME ARGS...: sdp-drake eval into OUT/NAME unless it is there
  local name=$1
  shift
  [ -f "$OUT/$name/results.json" ] || sdp-drake eval --checkpoint "$CKPT" --workers "$WORKERS" --no-progress \
    --resume --out "$OUT/$name" "$@"
}
mkdir -p "$OUT"
if [ -z "${PROTOCOL:-}" ]; then
  PROTOCOL=$OUT/protocol
  run_eval protocol --tasks $TASKS --episodes "$EPISODES" --seeds $SEEDS
fi
run_eval protocol_103-105 --tasks $TASKS --episodes "$EPISODES" --seeds $SEEDS_2
run_eval phrasing --tasks $TASKS --episodes "$EPISODES" --seeds $SEEDS --generalization phrasing
for g in unseen unseen_shape distractors camera; do
  run_eval "$g" --tasks $BLOCK_TASKS --episodes "$EPISODES" --seeds $SEEDS --generalization "$g"
done
run_eval chains --chains "$CHAINS" --seeds $SEEDS
[ "$STEER" = 0 ] || run_eval steer --tasks $TASKS --episodes 1 --seeds ${SEEDS%% *} --steer "$STEER"
for s in $MAIN_SEEDS; do
  d="$OUT/main_job/seed_$s"
  # sim's exit status is 1 when the episode fails: the summary it writes is the record; a folder
  # without one is a sim cut off before its end, which sim would refuse to write over
  [ -f "$d/summary.json" ] || { rm -rf "$d"; sdp-drake sim --instruction "put the red block in the bin" \
    --checkpoint "$CKPT" --seed "$s" --out "$d" > /dev/null || true; }
done
sdp-drake compare "$PROTOCOL" "$OUT/phrasing" --out "$OUT/comparison_phrasing.md" > /dev/null
for g in unseen unseen_shape distractors camera; do  # paired on the block tasks' episodes
  sdp-drake compare "$PROTOCOL" "$OUT/$g" --tasks $BLOCK_TASKS --out "$OUT/comparison_$g.md" > /dev/null
done
sdp-drake targets "$OUT" --scene "protocol=$PROTOCOL" --out "$OUT/targets.md"  # every target: met, missed, by how much
