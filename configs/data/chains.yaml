description: >-
  Episodes that start where a chain of tasks left the scene, as `sdp-drake eval --chains` runs
  them: the arm where the last task ended instead of at home, the drawer open or closed and the
  blocks in the bin or stacked as they were left. Whole successful expert episodes of each
  chainable task after one and after two chained tasks drawn from the episode's seed
  (systems/chains.py). Without them the policy meets such a start only in evaluation: the
  shipped sdp_default solves 6 of 8 first subtasks and 1 of 6 later ones (results/current/sdp_default/chains).
jobs:
  - group: after1
    tasks: [open_drawer, close_drawer, push_block, rotate_block, block_in_bin, stack_blocks]
    episodes: 50
    seed: 40
    after_tasks: 1
  - group: after2
    tasks: [open_drawer, close_drawer, push_block, rotate_block, block_in_bin, stack_blocks]
    episodes: 30
    seed: 41
    after_tasks: 2
