description: >-
  The paper's ablations (Table 3) at one common budget: the sdp config on its data for 5,000
  steps, a third of the full recipe's 15,000, so that all ten rows fit a 2-core machine (about
  35 minutes each). Every row below starts from this file and names only what it changes.
base: ../sdp.yaml
steps: 5000
