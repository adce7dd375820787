description: >-
  The sdp config with one change: an excursion's samples condition the denoiser on its skill only
  where their action chunk is that skill by its written definition (sdp_drake/skill_motion.py);
  the others are left out. An excursion and its way back last about one chunk each, so with every
  sample trained on, 34% of the chunks labelled "move up" rise as "move up" is defined and 55% of
  all excursion chunks are their skill (docs/skills.md#do-the-training-chunks-move-as-their-skill).
  The recipe's sdp forced to a skill moves as it in 37 of 216 forks.
base: sdp.yaml
policy:
  data:
    forced_skill_chunks: verified
