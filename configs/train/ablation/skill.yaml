description: "skill: + the router over the 8 skill prompts (one template) and the skill FFN."
base: base.yaml
variant: skill
