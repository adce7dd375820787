#!/usr/bin/env bash
# The README's results, end to end, with the project's own commands (seeded throughout):
# demonstrations of the 9 tasks, sdp / lcdp / dp trained on them at the default preset, each
# evaluated on the same seeds, and the shipped checkpoints exported.
#
# Training has two stages, as the README's table was made: STEPS steps for each variant (sdp
# with the paper's unsupervised router and its L_orth, a mean of cosines), then a warm restart
# (--init) of sdp and lcdp for FT_STEPS more steps with a fresh schedule, sdp now with the
# router supervised by the expert's skill labels and the squared-cosine L_orth (both today's
# defaults). dp keeps its first-stage weights.
#
#   bash scripts/reproduce_results.sh            # what the README's table used
#   STEPS=8000 EPISODES=20 bash scripts/reproduce_results.sh   # the full protocol (hours on 2 cores)
#
# Stages whose outputs exist are skipped, so an interrupted run continues where it stopped
# (training resumes from its last checkpoint).
set -euo pipefail
cd "$(dirname "$0")/.."
DEMOS=${DEMOS:-30}        # attempts per task (the expert succeeds on all; failures would be dropped)
STEPS=${STEPS:-5500}      # first-stage optimiser steps per policy (batch 32)
FT_STEPS=${FT_STEPS:-6000}  # second-stage steps of sdp and lcdp
EPISODES=${EPISODES:-3}   # evaluation episodes per task and seed
SEEDS=${SEEDS:-"100 101 102"}
TASKS="pick_block block_in_bin stack_blocks push_block rotate_block open_drawer close_drawer block_in_drawer two_blocks_in_bin"
VARIANTS="sdp lcdp dp"
export OMP_NUM_THREADS=1  # one core per training process: the variants train side by side

mkdir -p data runs results logs
for t in $TASKS; do
  [ -f "data/$t.hdf5" ] || sdp-drake collect --task "$t" --episodes "$DEMOS" --out "data/$t.hdf5" --seed 0 --workers 2 --no-progress
done

for v in $VARIANTS; do
  if [ -f "runs/$v/train_state.pt" ]; then resume=--resume; else resume=; fi
  [ "$v" = sdp ] && [ -z "$resume" ] && unsupervised="--set skill_label_weight=0 --set orth_form=cos" || unsupervised=
  sdp-drake train --data data/*.hdf5 --variant "$v" --out "runs/$v" --steps "$STEPS" --seed 0 \
    --fp16-export --no-progress $resume $unsupervised > "logs/train_$v.log" 2>&1 &
done
wait

for v in sdp lcdp; do
  if [ -f "runs/${v}_ft/train_state.pt" ]; then start="--resume"; else start="--init runs/$v"; fi
  [ "$v" = sdp ] && [ "$start" != --resume ] && labels="--set skill_label_weight=0.05 --set orth_form=cos2" || labels=
  sdp-drake train --data data/*.hdf5 --variant "$v" --out "runs/${v}_ft" --steps "$FT_STEPS" --seed 1 \
    --fp16-export --no-progress $start $labels > "logs/train_${v}_ft.log" 2>&1 &
done
wait

for v in $VARIANTS; do
  run="runs/$v"; [ -d "runs/${v}_ft" ] && run="runs/${v}_ft"
  [ "$v" = sdp ] && analysis="--skill-analysis --timeline" || analysis=
  [ -f "results/$v/results.json" ] || sdp-drake eval --checkpoint "$run/policy.safetensors" --tasks all \
    --episodes "$EPISODES" --seeds $SEEDS --workers 2 --no-progress $analysis --out "results/$v"
done

cp runs/sdp_ft/policy.safetensors models/checkpoints/sdp_default.safetensors
cp runs/sdp_ft/log.json models/checkpoints/sdp_default.log.json
cp runs/dp/policy.safetensors models/checkpoints/dp_default.safetensors
sdp-drake compare results/sdp results/lcdp results/dp --out results/comparison.md
