description: "sdp with FiLM skill conditioning instead of the skill FFN."
base: base.yaml
policy: {skill_cond: film}
