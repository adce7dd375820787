description: >-
  Labelled demonstrations no training recipe holds (seed 50), for the measurements made on
  demonstration frames rather than in closed loop: the router's agreement and NMI with the
  expert's skills, and the linear skill probe (sdp-drake diagnose skill-probe), on the same
  frames for every policy compared.
jobs:
  - group: demos
    tasks: [block_in_bin, block_in_drawer, close_drawer, open_drawer, pick_block, push_block,
            rotate_block, stack_blocks, two_blocks_in_bin]
    episodes: 10
    seed: 50
