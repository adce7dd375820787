description: >-
  The paper's ablations (Table 3) at one common budget: the sdp config on its data (the three
  recipes) for 5,000 steps, a quarter of the full config's 20,000, so that all ten rows fit a
  2-core machine (about 35 minutes each). Every row below starts from this file and names only
  what it changes.
base: ../sdp.yaml
steps: 5000
