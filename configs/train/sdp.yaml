description: >-
  The shipped sdp policy, from scratch in one run: the demonstrations of configs/data/sdp.yaml,
  the randomised scenes of configs/data/random.yaml (colours, distractors, camera, light,
  wording), the skill excursions of configs/data/excursions.yaml (every skill from states
  all along the tasks) and the chained starts of configs/data/chains.yaml (tasks begun where
  other tasks left the scene). The policy fields below depart from the preset for reasons given in
  docs/decisions.md. Its one run solves 63 of the protocol's 189 episodes, none long-horizon
  (docs/results.md#the-recipes-one-run); the shipped sdp_default is a chain's.
data:
  recipe: [configs/data/sdp.yaml, configs/data/random.yaml, configs/data/excursions.yaml, configs/data/chains.yaml]
  aux_blocks: true          # regress every block's (x, y) from the image tokens
  instructed_target: true   # and the named blocks', whose prediction conditions the denoiser
variant: sdp
preset: default
steps: 12000                # ~0.9 passes over the ~440,000 ticks: 49 min at the 125 samples/s of its run,
                            # 3 h 15 min at results/evidence/training-speed's 33; its last 3,000 did not pay
seed: 14
threads: 2
fp16_export: true
policy:
  model:
    keypoints: 8            # spatial-softmax keypoint tokens per image
    aux_condition: true     # the head's block positions condition the denoiser
  data:
    aug_shift: 0            # no random image shift: it hid where the block is
    aug_proprio: 0.05       # noise on proprioception against the copycat shortcut
    start_weight: 3         # an episode's first chunk drawn 3 times as often
    val_fraction: 0.02      # whole episodes held out: val_loss says where more steps stop paying
