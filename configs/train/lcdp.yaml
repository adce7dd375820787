description: "The lcdp baseline: the sdp config with only the variant changed."
base: sdp.yaml
variant: lcdp
