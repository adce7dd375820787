description: >-
  The paper's ablations (Table 3) at one common budget: the sdp config on its data (the four
  recipes) at its own 12,000 steps, so the dp, lcdp and sdp rows are the runs of
  configs/train/{dp,lcdp,sdp}.yaml. Ten rows at the 49 min of training and 7.5 min of protocol
  that the sdp run took here come to about 9.5 h, inside the 12 h the ablations may take
  (docs/results.md#what-an-experiment-costs). Every row below starts from this file and names
  only what it changes.
base: ../sdp.yaml
