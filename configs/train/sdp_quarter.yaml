description: >-
  Sizing the data: configs/train/sdp.yaml on a seeded quarter of its training episodes (inside
  sdp_half.yaml's half; the same held-out episodes, steps, batch and seed), so each episode is
  seen about four times as often.
base: sdp.yaml
policy:
  data:
    train_fraction: 0.25
