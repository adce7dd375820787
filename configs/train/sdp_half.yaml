description: >-
  Sizing the data: configs/train/sdp.yaml on a seeded half of its training episodes (the same
  held-out episodes, steps, batch and seed), so each episode is seen about twice as often.
base: sdp.yaml
policy:
  data:
    train_fraction: 0.5
