description: >-
  configs/data/excursions.yaml with each excursion and its way back lasting 2 s in place of one
  chunk (1 s), going twice as far at the same speed; the same seed draws the same excursions at
  the same points of the same episodes. In a 1 s excursion a chunk that starts k ticks in runs k
  ticks into the way back, so 55% of the excursions' labelled chunks are their skill (34% of
  "move up"); in a 2 s one every chunk that starts in its first second is the skill
  (tests/systems/test_excursions.py, docs/skills.md).
jobs:
  - group: excursions
    tasks: [block_in_bin, block_in_drawer, close_drawer, open_drawer, pick_block, push_block,
            rotate_block, stack_blocks, two_blocks_in_bin]
    episodes: 40
    seed: 30
    excursions: 3
    excursion_seconds: 2
    randomize: {colours: true, distractors: 1, camera_jitter_m: 0.03, camera_jitter_deg: 3, lighting: true, phrasings: true}
