description: >-
  How models/checkpoints/sdp_scratch.safetensors was made: the sdp config on the
  demonstrations of configs/data/sdp.yaml alone (no randomised scenes, no excursions), 15,000
  steps.
base: sdp.yaml
data:
  recipe: configs/data/sdp.yaml
steps: 15000
