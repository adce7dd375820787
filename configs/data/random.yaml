description: >-
  Randomised scenes beside configs/data/sdp.yaml, so that appearance and wording stop mattering:
  every episode paints the blocks from an 8-colour palette (named so in its instruction; purple
  and orange stay held out for evaluation), adds distractor objects, moves the static camera by
  up to 3 cm and 3 degrees, varies the light and the table colour, and draws its instruction from
  a bank of phrasings larger than the evaluation's (systems/randomize.py).
jobs:
  - group: demos                      # whole successful expert episodes
    tasks: [block_in_bin, block_in_drawer, close_drawer, open_drawer, pick_block, push_block,
            rotate_block, stack_blocks, two_blocks_in_bin]
    episodes: 30
    seed: 20
    randomize: {colours: true, distractors: 2, camera_jitter_m: 0.03, camera_jitter_deg: 3, lighting: true, phrasings: true}
  - group: noise                      # the arm pushed off the plan; the labels lead back to it
    tasks: {block_in_bin: 40, block_in_drawer: 20, close_drawer: 20, open_drawer: 20, pick_block: 40,
            push_block: 40, rotate_block: 40, stack_blocks: 40, two_blocks_in_bin: 20}
    seed: 21
    action_noise: 0.02
    randomize: {colours: true, distractors: 1, camera_jitter_m: 0.03, camera_jitter_deg: 3, lighting: true, phrasings: true}
  - group: starts                     # the first 2 s, where only the images say where to go
    tasks: [block_in_bin, pick_block, push_block, rotate_block, stack_blocks, two_blocks_in_bin]
    episodes: 200
    seed: 22
    max_seconds: 2
    randomize: {colours: true, distractors: 3, camera_jitter_m: 0.03, camera_jitter_deg: 3, lighting: true, phrasings: true}
  - group: grasp_yaw                  # from the yaw over the block, pushed off it
    tasks: {pick_block: 150, block_in_bin: 100}
    seed: 23
    from_skill: yaw
    max_seconds: 3
    action_noise: 0.02
    randomize: {colours: true, distractors: 2, camera_jitter_m: 0.03, camera_jitter_deg: 3, lighting: true, phrasings: true}
  - group: mid                        # from the lift before the move to the second block
    tasks: {stack_blocks: 150}
    seed: 24
    from_skill: move up
    max_seconds: 3.5
    randomize: {colours: true, distractors: 2, camera_jitter_m: 0.03, camera_jitter_deg: 3, lighting: true, phrasings: true}
