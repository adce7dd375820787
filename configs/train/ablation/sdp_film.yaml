description: "sdp with FiLM skill conditioning instead of the skill FFN."
base: base.yaml
policy: {model: {skill_cond: film}}
