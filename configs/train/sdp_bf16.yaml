description: >-
  Training in bfloat16: configs/train/sdp.yaml with the forward pass under torch.autocast in
  bfloat16, the same data, held-out episodes, steps, batch and seed. Its step ran 1.32x as fast
  as float32's on this CPU (results/evidence/training-speed/levers_bf16.json). Its one run solves
  59 of the protocol's 189 to the sdp run's 63 (p = 0.67, results/evidence/bf16/).
base: sdp.yaml
policy:
  optim:
    autocast: bf16
