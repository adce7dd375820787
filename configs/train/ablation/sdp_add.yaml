description: "sdp with the skill added to the condition instead of the skill FFN."
base: base.yaml
policy: {skill_cond: add}
