#!/usr/bin/env bash
# The README's results, end to end, with the project's own commands (seeded throughout):
# demonstrations of the 9 tasks, sdp / lcdp / dp trained on them at the default preset, each
# evaluated on the same seeds, and the shipped checkpoints exported.
#
# Training has two stages, as the README's table was made: STEPS steps for each variant (sdp
# with the paper's unsupervised router and its L_orth, a mean of cosines), then a warm restart
# (--init) of sdp and lcdp for FT_STEPS more steps with a fresh schedule, sdp now with the
# router supervised by the expert's skill labels and the squared-cosine L_orth (both today's
# defaults). A third stage adds noise-injected demonstrations (collect --action-noise: the arm
# pushed off the expert's plan, the labels on it) of every task and restarts sdp and lcdp from
# the second stage on all the demonstrations for NOISE_STEPS steps. A fourth stage repeats the
# third with noise on the proprioception in training (aug_proprio), which keeps the policy from
# extrapolating the arm's position instead of looking for the block. A fifth drops the random
# image shift and a sixth adds spatial-softmax keypoint tokens and oversamples the start frames.
# A seventh adds the auxiliary loss that regresses every block's (x, y) from the image tokens
# (--aux-blocks), an eighth feeds that head's prediction to the denoiser (aux_condition), a
# ninth adds many start scenes (collect --max-seconds: the first seconds of an episode), a
# tenth draws the start ticks more often, an eleventh (sdp) trains longer that way, a twelfth
# (sdp, from the tenth) adds the instructed target and a thirteenth (sdp) mid-task scenes of the
# move to the second block (README, Results). dp keeps its first-stage weights.
#
#   bash scripts/reproduce_results.sh            # what the README's table used
#   STEPS=8000 EPISODES=20 bash scripts/reproduce_results.sh   # the full protocol (hours on 2 cores)
#
# Stages whose outputs exist are skipped, so an interrupted run continues where it stopped
# (training resumes from its last checkpoint; a collection stopped part-way starts again).
set -euo pipefail
cd "$(dirname "$0")/.."
DEMOS=${DEMOS:-30}        # attempts per task (the expert succeeds on all; failures would be dropped)
STEPS=${STEPS:-5500}      # first-stage optimiser steps per policy (batch 32)
FT_STEPS=${FT_STEPS:-6000}  # second-stage steps of sdp and lcdp
NOISE_STEPS=${NOISE_STEPS:-7000}  # third-stage steps of sdp and lcdp
NOISE=${NOISE:-0.02}      # metres per horizontal axis of the noise-injected demonstrations
PROPRIO_NOISE=${PROPRIO_NOISE:-0.05}  # stage 4: std of the noise on normalised proprioception
LATE_STEPS=${LATE_STEPS:-5000}  # steps of stages 5, 6 and 7
COND_STEPS=${COND_STEPS:-3000}  # steps of stage 8
STARTS=${STARTS:-400}     # stage 9: start scenes per task whose first move depends on the scene
START_STEPS=${START_STEPS:-4000}  # steps of stage 9
EPISODES=${EPISODES:-3}   # evaluation episodes per task and seed
SEEDS=${SEEDS:-"100 101 102"}
TASKS="pick_block block_in_bin stack_blocks push_block rotate_block open_drawer close_drawer block_in_drawer two_blocks_in_bin"
VARIANTS="sdp lcdp dp"
# The sampler's own noise range (sampling_sigma_min/max) came after every run below but item
# 19's retraining: they were sampled over their training range, 0.001 to 80, when evaluated. Their
# fresh starts record that range (runs started with --init inherit it); training never reads
# the two fields, so the weights are the same with or without them.
LEGACY_SAMPLER="--set sampling_sigma_min=0.001 --set sampling_sigma_max=80"
export OMP_NUM_THREADS=1  # one core per training process: the variants train side by side

mkdir -p data runs results logs
# collected FILE: whether a collection wrote FILE to the end. One stopped by SIGTERM or SIGKILL
# leaves FILE (its completed episodes) with FILE.parts beside it; both are removed and the
# collection runs again from its first episode (collect refuses to write over them).
collected() {
  [ -f "$1" ] && [ ! -d "$1.parts" ] && return 0
  rm -rf "$1" "$1.parts"
  return 1
}
for t in $TASKS; do
  collected "data/$t.hdf5" || sdp-drake collect --task "$t" --episodes "$DEMOS" --out "data/$t.hdf5" --seed 0 --workers 2 --no-progress
done

for v in $VARIANTS; do
  if [ -f "runs/$v/train_state.pt" ]; then resume=--resume; else resume=; fi
  [ "$v" = sdp ] && [ -z "$resume" ] && unsupervised="--set skill_label_weight=0 --set orth_form=cos" || unsupervised=
  [ -z "$resume" ] && legacy=$LEGACY_SAMPLER || legacy=
  sdp-drake train --data data/*.hdf5 --variant "$v" --out "runs/$v" --steps "$STEPS" --seed 0 \
    --fp16-export --no-progress $resume $unsupervised $legacy > "logs/train_$v.log" 2>&1 &
done
wait

for v in sdp lcdp; do
  if [ -f "runs/${v}_ft/train_state.pt" ]; then start="--resume"; else start="--init runs/$v"; fi
  [ "$v" = sdp ] && [ "$start" != --resume ] && labels="--set skill_label_weight=0.05 --set orth_form=cos2" || labels=
  sdp-drake train --data data/*.hdf5 --variant "$v" --out "runs/${v}_ft" --steps "$FT_STEPS" --seed 1 \
    --fp16-export --no-progress $start $labels > "logs/train_${v}_ft.log" 2>&1 &
done
wait

# Stage 3: noise-injected demonstrations (seed 1: other scenes than the first 270), 60 per block
# task and 30 per drawer and long-horizon task, then sdp and lcdp on all of them.
mkdir -p data/noise
for spec in pick_block:60 block_in_bin:60 stack_blocks:60 push_block:60 rotate_block:60 \
            block_in_drawer:30 two_blocks_in_bin:30 open_drawer:30 close_drawer:30; do
  t=${spec%%:*}
  collected "data/noise/$t.hdf5" || sdp-drake collect --task "$t" --episodes "${spec##*:}" --out "data/noise/$t.hdf5" \
    --seed 1 --workers 2 --action-noise "$NOISE" --no-progress
done
TRAIN_DATA="data/*.hdf5 data/noise/*.hdf5"  # the demonstrations of stages 3-8 (a glob, unquoted below)
# sdp and lcdp from runs/V_$1 into runs/V_$2 on TRAIN_DATA for $3 steps with seed $4,
# side by side; $5...: the extra flags of a fresh start (a run already in runs/V_$2 is resumed).
# RESTART_VARIANTS (default "sdp lcdp") picks the variants.
warm_restart() {
  local from=$1 to=$2 steps=$3 seed=$4 v start; shift 4
  for v in ${RESTART_VARIANTS:-sdp lcdp}; do
    if [ -f "runs/${v}_$to/train_state.pt" ]; then start="--resume"; else start="--init runs/${v}_$from $*"; fi
    sdp-drake train --data $TRAIN_DATA --variant "$v" --out "runs/${v}_$to" \
      --steps "$steps" --seed "$seed" --fp16-export --no-progress $start > "logs/train_${v}_$to.log" 2>&1 &
  done
  wait
}
warm_restart ft noise "$NOISE_STEPS" 2

# Stage 4: the third stage again from the second stage's weights, with proprioception noise.
warm_restart ft pn "$NOISE_STEPS" 2 --set "aug_proprio=$PROPRIO_NOISE"
# Stage 5: from stage 4 without the random image shift (it hid where the block is, README).
warm_restart pn ns "$LATE_STEPS" 3 --set aug_shift=0
# Stage 6: from stage 5 with spatial-softmax keypoint tokens and the start frames weighted up.
warm_restart ns kp "$LATE_STEPS" 4 --set keypoints=8 --set start_weight=3
# Stage 7: from stage 6, also regressing every block's (x, y) from the image tokens.
warm_restart kp aux "$LATE_STEPS" 5 --aux-blocks
# Stage 8: from stage 7, the head's block positions also condition the denoiser (AdaLN).
warm_restart aux ac "$COND_STEPS" 6 --set aux_condition=true
# Stage 9: from stage 8 with the first 2 s of STARTS more episodes of every task whose first move
# depends on where the blocks are (seed 3), so that the start is no longer a few dozen scenes to
# memorise; start frames no longer weighted up (they are a quarter of the samples now).
mkdir -p data/starts
for t in pick_block block_in_bin stack_blocks push_block rotate_block two_blocks_in_bin; do
  collected "data/starts/$t.hdf5" || sdp-drake collect --task "$t" --episodes "$STARTS" --seed 3 --max-seconds 2 \
    --workers 2 --no-progress --out "data/starts/$t.hdf5"
done
TRAIN_DATA="$TRAIN_DATA data/starts/*.hdf5"
warm_restart ac st "$START_STEPS" 7 --set start_weight=1
# Stage 10, sdp alone (two torch threads): from stage 9 with each episode's first 10 ticks drawn
# 3 times as often again, so that most batches come from the starts.
RESTART_VARIANTS=sdp OMP_NUM_THREADS=2 warm_restart st st3 3000 8 --set start_weight=3
# Stage 11: stage 10's recipe for 6000 more steps. lcdp runs its stages 10, 11 and 12 beside
# sdp's 11 and 12; stage 12 is from stage 10 (not 11) with the instructed target: a head
# regresses the (x, y) of the blocks the instruction names and its prediction conditions the
# denoiser.
(RESTART_VARIANTS=lcdp warm_restart st st3 3000 8 --set start_weight=3
 RESTART_VARIANTS=lcdp warm_restart st3 st4 6000 9 --set start_weight=3
 RESTART_VARIANTS=lcdp warm_restart st3 tg 5000 9 --aux-blocks --instructed-target --set start_weight=3) &
RESTART_VARIANTS=sdp warm_restart st3 st4 6000 9 --set start_weight=3
RESTART_VARIANTS=sdp warm_restart st3 tg 5000 9 --aux-blocks --instructed-target --set start_weight=3
wait
# Stage 13, sdp alone (two torch threads): from stage 12 with mid-task scenes (collect
# --from-skill: 3.5 s from the lift that precedes the move to the second block, 200 scenes each
# of stack_blocks and two_blocks_in_bin, seed 4) beside the first half of stage 3's noisy
# demonstrations and of stage 9's start scenes (the same seeds: the same scenes).
mkdir -p data/mid data/s13/noise data/s13/starts
collected data/mid/stack_blocks.hdf5 || sdp-drake collect --task stack_blocks --episodes 200 --seed 4 \
  --from-skill "move up" --skill-onset 1 --max-seconds 3.5 --workers 2 --no-progress --out data/mid/stack_blocks.hdf5
collected data/mid/two_blocks_in_bin.hdf5 || sdp-drake collect --task two_blocks_in_bin --episodes 200 --seed 4 \
  --from-skill "move up" --skill-onset 2 --max-seconds 3.5 --workers 2 --no-progress --out data/mid/two_blocks_in_bin.hdf5
for spec in pick_block:30 block_in_bin:30 stack_blocks:30 push_block:30 rotate_block:30 \
            block_in_drawer:15 two_blocks_in_bin:15 open_drawer:15 close_drawer:15; do
  t=${spec%%:*}
  collected "data/s13/noise/$t.hdf5" || sdp-drake collect --task "$t" --episodes "${spec##*:}" --seed 1 \
    --action-noise "$NOISE" --workers 2 --no-progress --out "data/s13/noise/$t.hdf5"
done
for t in pick_block block_in_bin stack_blocks push_block rotate_block two_blocks_in_bin; do
  collected "data/s13/starts/$t.hdf5" || sdp-drake collect --task "$t" --episodes 200 --seed 3 --max-seconds 2 \
    --workers 2 --no-progress --out "data/s13/starts/$t.hdf5"
done
TRAIN_DATA="data/*.hdf5 data/s13/noise/*.hdf5 data/s13/starts/*.hdf5 data/mid/*.hdf5"
# From stage 12's exported policy (EMA weights, fp16: the checkpoint shipped before stage 13),
# as the README's stage 13 was trained on a machine that had only the shipped file.
if [ -f runs/sdp_mid/train_state.pt ]; then start="--resume"; else start="--init runs/sdp_tg/policy.safetensors"; fi
sdp-drake train --data $TRAIN_DATA --variant sdp --out runs/sdp_mid --steps 4000 --seed 10 --threads 2 \
  --fp16-export --no-progress $start > logs/train_sdp_mid.log 2>&1
# Stage 14, sdp alone: from stage 13 with 600 more mid-task scenes (seed 4) where the stage-13
# policy went wrong: the grasp of pick_block from the yaw over the block (3 s, with the action
# noise of stage 3, so that the hover starts off the block and the labels lead back over it),
# rotate_block from the gripper closing (5 s), and block_in_drawer from the lift off the opened
# drawer's handle to the block (4.5 s).
mkdir -p data/mid14
collected data/mid14/pick_block.hdf5 || sdp-drake collect --task pick_block --episodes 200 --seed 4 \
  --from-skill yaw --skill-onset 1 --max-seconds 3 --action-noise "$NOISE" --workers 2 --no-progress --out data/mid14/pick_block.hdf5
collected data/mid14/rotate_block.hdf5 || sdp-drake collect --task rotate_block --episodes 200 --seed 4 \
  --from-skill "close the gripper" --skill-onset 1 --max-seconds 5 --workers 2 --no-progress --out data/mid14/rotate_block.hdf5
collected data/mid14/block_in_drawer.hdf5 || sdp-drake collect --task block_in_drawer --episodes 200 --seed 4 \
  --from-skill "move up" --skill-onset 1 --max-seconds 4.5 --workers 2 --no-progress --out data/mid14/block_in_drawer.hdf5
if [ -f runs/sdp_mid14/train_state.pt ]; then start="--resume"; else start="--init runs/sdp_mid"; fi
sdp-drake train --data $TRAIN_DATA data/mid14/*.hdf5 --variant sdp --out runs/sdp_mid14 --steps 5000 --seed 11 \
  --threads 2 --fp16-export --no-progress $start > logs/train_sdp_mid14.log 2>&1
# Stage 15, sdp alone: from stage 14 with blocks drawn from a wider region than evaluation's
# (collect --block-region, seed 5): 200 start scenes per block task, stage 14's pick_block and
# rotate_block scenes and stage 13's stack_blocks scenes again, and (seed 6) grasp scenes from
# the descent onto the first block with the descent and grasp executed off the plan
# (--grasp-offset: off-centre grasps, the labels that lift them).
WIDE="--block-region 0.34 0.565 -0.16 0.18"
mkdir -p data/wide/starts data/wide/mid data/wide/grasp
for t in pick_block block_in_bin stack_blocks push_block rotate_block two_blocks_in_bin; do
  collected "data/wide/starts/$t.hdf5" || sdp-drake collect --task "$t" --episodes 200 --seed 5 --max-seconds 2 $WIDE \
    --workers 2 --no-progress --out "data/wide/starts/$t.hdf5"
done
for spec in "pick_block|yaw|3|--action-noise $NOISE" "rotate_block|close the gripper|5|" "stack_blocks|move up|3.5|"; do
  IFS='|' read -r t skill s extra <<< "$spec"
  collected "data/wide/mid/$t.hdf5" || sdp-drake collect --task "$t" --episodes 200 --seed 5 --from-skill "$skill" \
    --skill-onset 1 --max-seconds "$s" $extra $WIDE --workers 2 --no-progress --out "data/wide/mid/$t.hdf5"
done
for spec in pick_block:200:4 block_in_bin:150:4 stack_blocks:150:4 rotate_block:200:6; do
  IFS=: read -r t n s <<< "$spec"
  collected "data/wide/grasp/$t.hdf5" || sdp-drake collect --task "$t" --episodes "$n" --seed 6 --from-skill "move down" \
    --skill-onset 1 --max-seconds "$s" $WIDE --grasp-offset 0.012 --workers 2 --no-progress --out "data/wide/grasp/$t.hdf5"
done
if [ -f runs/sdp_wide/train_state.pt ]; then start="--resume"; else start="--init runs/sdp_mid14"; fi
sdp-drake train --data $TRAIN_DATA data/mid14/*.hdf5 data/wide/*/*.hdf5 --variant sdp --out runs/sdp_wide --steps 5000 \
  --seed 13 --threads 2 --fp16-export --no-progress $start > logs/train_sdp_wide.log 2>&1
# Issue 3's "default preset in one to two hours": stage 14's recipe (its config fields, set
# here instead of inherited through --init) on stage 14's data, from scratch, in one run; and
# the same for lcdp, issue 4's comparison at equal training.
SCRATCH_RECIPE="--aux-blocks --instructed-target --set keypoints=8 --set aug_shift=0 --set aug_proprio=0.05
  --set start_weight=3 --set aux_condition=true"
for v in sdp lcdp; do
  if [ -f "runs/${v}_scratch/train_state.pt" ]; then start="--resume"; else start="$SCRATCH_RECIPE $LEGACY_SAMPLER"; fi
  sdp-drake train --data $TRAIN_DATA data/mid14/*.hdf5 --variant "$v" --out "runs/${v}_scratch" --steps 15000 \
    --seed 12 --threads 2 --fp16-export --no-progress $start > "logs/train_${v}_scratch.log" 2>&1
done
# Stage 16's fine-tune (the wide scenes and off-centre grasps) from each from-scratch run: the
# equal-training comparison again, on the shipped checkpoint's data. The README's runs went side
# by side with one torch thread each (the thread count changes the float sums, so it is kept);
# here one at a time, since two of them hold about 23 GB.
for v in sdp lcdp; do
  if [ -f "runs/${v}_scratch_wide/train_state.pt" ]; then start="--resume"; else start="--init runs/${v}_scratch"; fi
  sdp-drake train --data $TRAIN_DATA data/mid14/*.hdf5 data/wide/*/*.hdf5 --variant "$v" --out "runs/${v}_scratch_wide" \
    --steps 5000 --seed 13 --threads 1 --fp16-export --no-progress $start > "logs/train_${v}_scratch_wide.log" 2>&1
done
# The same recipe from scratch on all of stage 15's data, sdp alone on both threads: issue 3's
# bar again, on the shipped checkpoint's data in one run; 15,000 steps (training item 19), then
# 20,000 (item 20, the cosine schedule stretched with them: the longest that fits two hours),
# then 15,000 with the named blocks' yaw in the instructed target (item 21). Each entry is
# run:steps:extra options. Item 19 was trained again with the code that gave the sampler its
# range (sessions 21-22; the first run's weights were lost with a machine), and samples over it.
for run in sdp_scratch_all:15000: sdp_scratch_all_20k:20000: sdp_scratch_yaw:15000:--target-yaw; do
  IFS=: read -r name steps extra <<< "$run"
  [ "$name" = sdp_scratch_all ] || extra="$extra $LEGACY_SAMPLER"
  if [ -f "runs/$name/train_state.pt" ]; then start="--resume"; else start="$SCRATCH_RECIPE $extra"; fi
  sdp-drake train --data $TRAIN_DATA data/mid14/*.hdf5 data/wide/*/*.hdf5 --variant sdp --out "runs/$name" \
    --steps "$steps" --seed 14 --threads 2 --fp16-export --no-progress $start > "logs/train_$name.log" 2>&1
done

for v in $VARIANTS; do
  run="runs/$v"; [ -d "runs/${v}_noise" ] && run="runs/${v}_noise"
  [ "$v" = sdp ] && analysis="--skill-analysis --timeline" || analysis=
  [ -f "results/$v/results.json" ] || sdp-drake eval --checkpoint "$run/policy.safetensors" --tasks all \
    --episodes "$EPISODES" --seeds $SEEDS --workers 2 --no-progress $analysis --out "results/$v"
done

# Stages 4, 6, 8 and 9, on the first two episodes per task and seed of the table's.
for stage in pn:stage4 kp:stage6 ac:stage8 st:stage9; do
  for v in sdp lcdp; do
    [ -f "results/${stage#*:}/$v/results.json" ] || sdp-drake eval --checkpoint "runs/${v}_${stage%%:*}/policy.safetensors" \
      --tasks all --episodes 2 --seeds $SEEDS --workers 2 --no-progress --out "results/${stage#*:}/$v"
  done
done
for stage in sdp_st3:stage10/sdp lcdp_st3:stage10/lcdp sdp_st4:stage11/sdp lcdp_st4:stage11/lcdp sdp_tg:stage12/sdp lcdp_tg:stage12/lcdp sdp_mid:stage13/sdp sdp_mid14:stage14/sdp; do
  [ -f "results/${stage#*:}/results.json" ] || sdp-drake eval --checkpoint "runs/${stage%%:*}/policy.safetensors" \
    --tasks all --episodes 2 --seeds $SEEDS --workers 2 --no-progress --out "results/${stage#*:}"
done
# Stages 12, 13 and 14 again on 54 other episodes (seeds 103-105).
for stage in sdp_tg:stage12 sdp_mid:stage13 sdp_mid14:stage14; do
  [ -f "results/${stage#*:}_seeds103-105/sdp/results.json" ] || sdp-drake eval --tasks all --episodes 2 \
    --checkpoint "runs/${stage%%:*}/policy.safetensors" --seeds 103 104 105 --workers 2 --no-progress \
    --out "results/${stage#*:}_seeds103-105/sdp"
done

# Stages 14 and 15, dp, the from-scratch runs and their wide fine-tunes on the protocol's 3 seeds
# with 7 episodes per task and seed (21 per task); all but dp also on 3 other seeds. Item 19's
# first run was evaluated over the range it trained on, so its retrained weights are given it.
ITEM19_RANGE="--sigma-range 0.001 80"
for run in sdp_mid14:stage14_protocol/sdp dp:dp_protocol/dp sdp_scratch:scratch_protocol/sdp \
           lcdp_scratch:scratch_protocol/lcdp sdp_wide:stage15_protocol/sdp \
           sdp_scratch_wide:scratch_wide_protocol/sdp lcdp_scratch_wide:scratch_wide_protocol/lcdp \
           sdp_scratch_all:scratch_all_protocol/sdp sdp_scratch_all_20k:scratch_all_20k_protocol/sdp \
           sdp_scratch_yaw:scratch_yaw_protocol/sdp; do
  [ "${run%%:*}" = sdp_scratch_all ] && range=$ITEM19_RANGE || range=
  [ -f "results/${run#*:}/results.json" ] || sdp-drake eval --checkpoint "runs/${run%%:*}/policy.safetensors" \
    --tasks all --episodes 7 --seeds $SEEDS --workers 2 --no-progress $range --out "results/${run#*:}"
  cp "runs/${run%%:*}/log.json" "results/${run#*:}/train_log.json"  # the training's log beside its results
done
# Item 20 sampled in 16 denoising steps instead of 4, on the protocol's episodes of the main job's two tasks.
[ -f results/scratch_all_20k_nd16_grasp/sdp/results.json ] || sdp-drake eval --denoise-steps 16 \
  --checkpoint runs/sdp_scratch_all_20k/policy.safetensors --tasks pick_block block_in_bin --episodes 7 --seeds $SEEDS \
  --workers 2 --no-progress --out results/scratch_all_20k_nd16_grasp/sdp
# ... and on the other seven tasks' protocol episodes, one folder per task (each kept as it
# ends): with the two above, all 189 at 16 steps.
REST="push_block open_drawer close_drawer rotate_block stack_blocks block_in_drawer two_blocks_in_bin"
for t in $REST; do
  [ -f "results/scratch_all_20k_nd16_parts/$t/results.json" ] || sdp-drake eval --denoise-steps 16 --tasks "$t" \
    --checkpoint runs/sdp_scratch_all_20k/policy.safetensors --episodes 7 --seeds $SEEDS --workers 2 --no-progress \
    --out "results/scratch_all_20k_nd16_parts/$t"
done
# Item 20 at the default 4 steps over the sampler's noise range of today's configs (0.05 to
# 2.5; its checkpoint predates those fields, so it is given), on all 189.
[ -f results/scratch_all_20k_sigma_protocol/sdp/results.json ] || sdp-drake eval --sigma-range 0.05 2.5 \
  --checkpoint runs/sdp_scratch_all_20k/policy.safetensors --tasks all --episodes 7 --seeds $SEEDS --workers 2 \
  --no-progress --out results/scratch_all_20k_sigma_protocol/sdp
# Item 19 trained again (sessions 21-22), over its config's range (today's default), on the
# protocol's 189 episodes and on the 189 of seeds 103-105.
for seeds in "$SEEDS": "103 104 105":_seeds103-105; do
  out="results/scratch_all_v2_protocol${seeds#*:}/sdp"
  [ -f "$out/results.json" ] || sdp-drake eval --checkpoint runs/sdp_scratch_all/policy.safetensors --tasks all \
    --episodes 7 --seeds ${seeds%%:*} --workers 2 --no-progress --out "$out"
done
cp runs/sdp_scratch_all/log.json results/scratch_all_v2_protocol/sdp/train_log.json
# ... and in the main job with seeds 0-3 (sim exits 1 when the task fails; a crash leaves no
# summary.json to copy and stops the script).
for s in 0 1 2 3; do
  out="results/scratch_all_v2_main_job/seed_$s"
  [ -f "$out/summary.json" ] && continue
  rm -rf "logs/sim_v2_$s"; mkdir -p "$out"
  sdp-drake sim --instruction "put the red block in the bin" --checkpoint runs/sdp_scratch_all/policy.safetensors \
    --seed "$s" --out "logs/sim_v2_$s" > "logs/sim_v2_$s.log" 2>&1 || true
  cp "logs/sim_v2_$s/summary.json" "logs/sim_v2_$s/skill_timeline.png" "$out/"
done
# ... and the shipped stage 15 (which keeps its old range by default) over the new one.
[ -f results/stage15_sigma_protocol/sdp/results.json ] || sdp-drake eval --sigma-range 0.05 2.5 \
  --checkpoint runs/sdp_wide/policy.safetensors --tasks all --episodes 7 --seeds $SEEDS --workers 2 \
  --no-progress --out results/stage15_sigma_protocol/sdp
for run in sdp_wide:stage15 sdp_mid14:stage14 sdp_scratch:scratch lcdp_scratch:scratch sdp_scratch_wide:scratch_wide \
           lcdp_scratch_wide:scratch_wide sdp_scratch_all:scratch_all; do
  out="results/${run#*:}_protocol_seeds103-105/${run%%_*}"  # .../sdp or .../lcdp
  [ "${run%%:*}" = sdp_scratch_all ] && range=$ITEM19_RANGE || range=
  [ -f "$out/results.json" ] || sdp-drake eval --tasks all --episodes 7 --checkpoint "runs/${run%%:*}/policy.safetensors" \
    --seeds 103 104 105 --workers 2 --no-progress $range --out "$out"
done
# Stage 15 with two distractors and with an unseen object, on 4 block tasks.
for g in unseen distractors; do
  [ -f "results/generalization_stage15/$g/results.json" ] || sdp-drake eval --checkpoint runs/sdp_wide/policy.safetensors \
    --tasks pick_block block_in_bin push_block rotate_block --episodes 3 --seeds $SEEDS --generalization "$g" \
    --workers 2 --no-progress --out "results/generalization_stage15/$g"
done

# The shipped sdp checkpoint is stage 15's, the best on the 189 episodes (README, Results).
cp runs/sdp_wide/policy.safetensors models/checkpoints/sdp_default.safetensors
cp runs/sdp_wide/log.json models/checkpoints/sdp_default.log.json
cp runs/dp/policy.safetensors models/checkpoints/dp_default.safetensors
# lcdp's equal-training baseline (the from-scratch run), so that the comparison re-evaluates
# without its 72-minute training.
cp runs/lcdp_scratch/policy.safetensors models/checkpoints/lcdp_scratch.safetensors
cp runs/lcdp_scratch/log.json models/checkpoints/lcdp_scratch.log.json
# sdp's one-run from-scratch policy (training item 19, trained again in sessions 21-22), so that its
# evaluations need neither its data nor its hour and three quarters of training.
cp runs/sdp_scratch_all/policy.safetensors models/checkpoints/sdp_scratch.safetensors
cp runs/sdp_scratch_all/log.json models/checkpoints/sdp_scratch.log.json
sdp-drake compare results/sdp results/lcdp results/dp --out results/comparison.md
# compare_as OUT RESULTS:NAME...: sdp-drake compare on copies of the results folders, each
# named NAME (compare names its columns after the folders). RESULTS may be A+B+... (one
# evaluation in parts over its tasks), which compare merges under A's name.
compare_as() {
  local out=$1 dir p src first rest cols=(); shift; dir=$(mktemp -d)
  for p in "$@"; do
    src=${p%%:*}; first=${src%%+*}; rest=${src#"$first"}
    cp -r "results/$first" "$dir/${p#*:}"; cols+=("$dir/${p#*:}${rest//+/+results/}")
  done
  sdp-drake compare "${cols[@]}" --out "$out"
}
compare_as results/comparison_stages10-12.md stage12/sdp:sdp_stage12 stage12/lcdp:lcdp_stage12 \
  stage11/sdp:sdp_stage11 stage10/sdp:sdp_stage10 stage10/lcdp:lcdp_stage10
compare_as results/comparison_stages12-13.md stage13/sdp:sdp_stage13 stage12/sdp:sdp_stage12 stage12/lcdp:lcdp_stage12
compare_as results/comparison_stages12-13_seeds103-105.md stage13_seeds103-105/sdp:sdp_stage13 \
  stage12_seeds103-105/sdp:sdp_stage12
compare_as results/comparison_stages13-14.md stage14/sdp:sdp_stage14 stage13/sdp:sdp_stage13
compare_as results/comparison_stages13-14_seeds103-105.md stage14_seeds103-105/sdp:sdp_stage14 \
  stage13_seeds103-105/sdp:sdp_stage13
compare_as results/comparison_scratch_protocol.md scratch_protocol/sdp:sdp_scratch \
  scratch_protocol/lcdp:lcdp_scratch stage14_protocol/sdp:sdp_stage14 dp_protocol/dp:dp
compare_as results/comparison_protocol.md stage15_protocol/sdp:sdp_stage15 scratch_protocol/sdp:sdp_scratch \
  scratch_protocol/lcdp:lcdp_scratch dp_protocol/dp:dp
compare_as results/comparison_stage15_protocol.md stage15_protocol/sdp:sdp_stage15 stage14_protocol/sdp:sdp_stage14 \
  scratch_protocol/sdp:sdp_scratch dp_protocol/dp:dp
compare_as results/comparison_scratch_protocol_seeds103-105.md scratch_protocol_seeds103-105/sdp:sdp_scratch \
  scratch_protocol_seeds103-105/lcdp:lcdp_scratch
compare_as results/comparison_stages14-15_protocol_seeds103-105.md stage15_protocol_seeds103-105/sdp:sdp_stage15 \
  stage14_protocol_seeds103-105/sdp:sdp_stage14
compare_as results/comparison_scratch_wide_protocol.md scratch_wide_protocol/sdp:sdp_scratch_wide \
  scratch_wide_protocol/lcdp:lcdp_scratch_wide scratch_protocol/sdp:sdp_scratch scratch_protocol/lcdp:lcdp_scratch
compare_as results/comparison_scratch_wide_protocol_seeds103-105.md scratch_wide_protocol_seeds103-105/sdp:sdp_scratch_wide \
  scratch_wide_protocol_seeds103-105/lcdp:lcdp_scratch_wide
compare_as results/comparison_scratch_all_protocol.md scratch_all_protocol/sdp:sdp_scratch_all \
  scratch_protocol/sdp:sdp_scratch scratch_protocol/lcdp:lcdp_scratch stage15_protocol/sdp:sdp_stage15
compare_as results/comparison_scratch_all_protocol_seeds103-105.md scratch_all_protocol_seeds103-105/sdp:sdp_scratch_all \
  scratch_protocol_seeds103-105/sdp:sdp_scratch stage15_protocol_seeds103-105/sdp:sdp_stage15
compare_as results/comparison_scratch_all_20k_protocol.md scratch_all_20k_protocol/sdp:sdp_scratch_all_20k \
  scratch_all_protocol/sdp:sdp_scratch_all stage15_protocol/sdp:sdp_stage15
ND16="scratch_all_20k_nd16_grasp/sdp$(printf '+scratch_all_20k_nd16_parts/%s' $REST):sdp_scratch_all_20k_nd16"  # all 189
compare_as results/comparison_scratch_all_20k_nd16_protocol.md "$ND16" \
  scratch_all_20k_protocol/sdp:sdp_scratch_all_20k stage15_protocol/sdp:sdp_stage15
compare_as results/comparison_scratch_all_20k_sigma_protocol.md scratch_all_20k_sigma_protocol/sdp:sdp_scratch_all_20k_sigma \
  scratch_all_20k_protocol/sdp:sdp_scratch_all_20k "$ND16"
compare_as results/comparison_stage15_sigma_protocol.md stage15_sigma_protocol/sdp:sdp_stage15_sigma \
  stage15_protocol/sdp:sdp_stage15
compare_as results/comparison_scratch_all_v2_protocol.md scratch_all_v2_protocol/sdp:sdp_scratch_all_v2 \
  scratch_all_protocol/sdp:sdp_scratch_all scratch_all_20k_sigma_protocol/sdp:sdp_scratch_all_20k_sigma \
  stage15_protocol/sdp:sdp_stage15
compare_as results/comparison_scratch_all_v2_protocol_seeds103-105.md \
  scratch_all_v2_protocol_seeds103-105/sdp:sdp_scratch_all_v2 scratch_all_protocol_seeds103-105/sdp:sdp_scratch_all \
  stage15_protocol_seeds103-105/sdp:sdp_stage15
compare_as results/comparison_scratch_yaw_protocol.md scratch_yaw_protocol/sdp:sdp_scratch_yaw \
  scratch_all_protocol/sdp:sdp_scratch_all stage15_protocol/sdp:sdp_stage15
# Is the expert's skill readable from each policy's mean vision-language token (README, Results)?
python scripts/skill_probe.py --threads 1 --checkpoint runs/sdp_scratch/policy.safetensors \
  models/checkpoints/lcdp_scratch.safetensors models/checkpoints/sdp_default.safetensors \
  models/checkpoints/dp_default.safetensors | tail -1 > results/skill_probe/scratch_and_shipped.json
# The grasp-yaw decision offline (README, Results): the shipped sdp and the from-scratch lcdp at
# the first tick of the expert's "yaw" skill, 4 noise seeds per frame, in 4 and in 16 steps, on
# 20 fresh scenes per task (seed 50, no training file holds them).
mkdir -p data/heldout results/yaw_onset_probe
for t in pick_block block_in_bin; do
  collected "data/heldout/$t.hdf5" || sdp-drake collect --task "$t" --episodes 20 --seed 50 --workers 2 --no-progress \
    --out "data/heldout/$t.hdf5"
  for n in 4 16; do
    python scripts/offline_chunk_error.py --data "data/heldout/$t.hdf5" --checkpoint models/checkpoints/sdp_default.safetensors \
      models/checkpoints/lcdp_scratch.safetensors --demos 20 --shift 0 --samples 4 --denoise-steps "$n" \
      | tail -1 > "results/yaw_onset_probe/${t}_nd$n.json"
  done
done
