description: >-
  Training longer: configs/train/sdp.yaml with 24,000 steps in place of 12,000 (the cosine
  schedule stretches with them), the same data, held-out episodes, batch and seed. At 12,000
  steps of 32 samples the recipe run passes about 0.9 times over the ticks of each of its four
  recipes; sdp_scratch passes twice over the demonstrations of configs/data/sdp.yaml alone in
  15,000 steps and solves 104 of the protocol's 189 to the recipe run's 63, whose failures
  hover above the block (docs/results.md#the-recipes-one-run).
base: sdp.yaml
steps: 24000
