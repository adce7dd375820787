description: >-
  Every skill executed from states all along the tasks, so that forcing a skill steers the arm
  anywhere: whole expert episodes into which the expert inserts three single skills, each from
  where the arm is at a point its plan allows (free space, carrying a lifted block; at an object,
  as at a grasp, a lift or the gripper), lasting
  at least a chunk and then undone (systems/excursions.py). Their ticks are marked in the file
  (forced_skills); training conditions the denoiser on the skill executed there and leaves them
  out of the router's labels. The scenes are randomised as in configs/data/random.yaml.
jobs:
  - group: excursions
    tasks: [block_in_bin, block_in_drawer, close_drawer, open_drawer, pick_block, push_block,
            rotate_block, stack_blocks, two_blocks_in_bin]
    episodes: 40
    seed: 30
    excursions: 3
    randomize: {colours: true, distractors: 1, camera_jitter_m: 0.03, camera_jitter_deg: 3, lighting: true, phrasings: true}
