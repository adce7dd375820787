description: "sdp with the skill concatenated to the condition instead of the skill FFN."
base: base.yaml
policy: {skill_cond: concat}
