description: "sdp: + the compositional prompt ensemble: the full model, skill FFN."
base: base.yaml
variant: sdp
