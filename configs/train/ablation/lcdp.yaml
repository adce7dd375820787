description: "lcdp: + language (instruction tokens, cross-attention)."
base: base.yaml
variant: lcdp
