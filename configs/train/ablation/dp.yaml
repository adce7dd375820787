description: "dp: no language (image and proprioception tokens, AdaLN)."
base: base.yaml
variant: dp
