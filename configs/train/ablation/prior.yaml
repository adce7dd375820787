description: "prior: + the prior injection (proprioception into the AdaLN controller)."
base: base.yaml
variant: prior
