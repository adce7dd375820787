description: >-
  The shipped sdp policy, from scratch in one run on configs/data/sdp.yaml. The policy fields
  below depart from the preset for reasons given in docs/decisions.md.
data:
  recipe: configs/data/sdp.yaml
  aux_blocks: true          # regress every block's (x, y) from the image tokens
  instructed_target: true   # and the named blocks', whose prediction conditions the denoiser
variant: sdp
preset: default
steps: 15000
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
