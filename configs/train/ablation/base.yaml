description: >-
  The paper's ablations (Table 3) at one common budget: the sdp config on its data (the four
  recipes) for 5,000 steps, 42% of the full config's 12,000, so that all ten rows fit a
  2-core machine (about 1 h 20 min each at the 33 samples/s measured here,
  results/evidence/training-speed). Every row below starts from this file and names only
  what it changes.
base: ../sdp.yaml
steps: 5000
