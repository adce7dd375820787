description: >-
  sdp as the paper has it: the router learns from the diffusion loss alone (no skill labels),
  the paper's orthogonality loss (a mean of cosines), no auxiliary block heads, and no
  load-balancing term.
base: base.yaml
data: {aux_blocks: false, instructed_target: false}
policy:
  model: {aux_condition: false}
  optim: {skill_label_weight: 0, orth_form: cos, router_balance_weight: 0}
