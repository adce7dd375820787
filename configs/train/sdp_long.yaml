description: >-
  Training longer: configs/train/sdp_bf16.yaml (the sdp config in bfloat16, level with float32:
  59 against 63 of 189, p = 0.67) with 24,000 steps in place of 12,000 (the cosine schedule
  stretches with them), the same data, held-out episodes, batch and seed. At 12,000 steps the
  recipe run passes about 0.9 times over each episode; the same config on half the episodes
  (1.7 passes) solves 87 of the protocol's 189 to its 63 (docs/results.md#the-recipes-one-run).
base: sdp_bf16.yaml
steps: 24000
