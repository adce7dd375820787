description: "sdp with the skill concatenated to the condition instead of the skill FFN."
base: base.yaml
policy: {model: {skill_cond: concat}}
