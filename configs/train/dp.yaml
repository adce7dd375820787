description: "The dp baseline: the sdp config with only the variant changed."
base: sdp.yaml
variant: dp
