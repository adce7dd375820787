description: >-
  The demonstrations behind the from-scratch sdp, lcdp and dp policies: whole expert episodes of
  the nine tasks, noise-injected ones, and many short start, mid-task and grasp scenes where a
  policy has to read the blocks' positions from the images (docs/data.md says why each is here).
# Training reads the files in the order written here (groups, then tasks), the order the
# from-scratch sdp checkpoint was trained on; changing it changes the batches.
jobs:
  - group: demos                      # whole successful expert episodes
    tasks: [block_in_bin, block_in_drawer, close_drawer, open_drawer, pick_block, push_block,
            rotate_block, stack_blocks, two_blocks_in_bin]
    episodes: 30
    seed: 0
  - group: noise                      # the arm pushed off the plan; the labels lead back to it
    tasks: {block_in_bin: 60, block_in_drawer: 30, close_drawer: 30, open_drawer: 30, pick_block: 60,
            push_block: 60, rotate_block: 60, stack_blocks: 60, two_blocks_in_bin: 30}
    seed: 1
    action_noise: 0.02
  - group: starts                     # the first 2 s: the first move depends on the scene
    tasks: [block_in_bin, pick_block, push_block, rotate_block, stack_blocks, two_blocks_in_bin]
    episodes: 400
    seed: 3
    max_seconds: 2
  - group: mid                        # from the lift before the move to the second block
    tasks: {stack_blocks: 200}
    seed: 4
    from_skill: move up
    skill_onset: 1
    max_seconds: 3.5
  - group: mid2
    tasks: {two_blocks_in_bin: 200}
    seed: 4
    from_skill: move up
    skill_onset: 2
    max_seconds: 3.5
  - group: drawer_to_block            # block_in_drawer from the lift off the opened drawer
    tasks: {block_in_drawer: 200}
    seed: 4
    from_skill: move up
    max_seconds: 4.5
  - group: grasp_yaw                  # pick_block from the yaw over the block, pushed off it
    tasks: {pick_block: 200}
    seed: 4
    from_skill: yaw
    max_seconds: 3
    action_noise: 0.02
  - group: regrasp                    # rotate_block from the gripper closing
    tasks: {rotate_block: 200}
    seed: 4
    from_skill: close the gripper
    max_seconds: 5
  - group: offcentre_grasp            # descent and grasp executed off the plan: off-centre grasps
    tasks: {block_in_bin: 150, pick_block: 200}
    seed: 6
    from_skill: move down
    max_seconds: 4
    grasp_offset: 0.012
    block_region: [0.34, 0.565, -0.16, 0.18]
  - group: offcentre_regrasp
    tasks: {rotate_block: 200}
    seed: 6
    from_skill: move down
    max_seconds: 6
    grasp_offset: 0.012
    block_region: [0.34, 0.565, -0.16, 0.18]
  - group: offcentre_stack
    tasks: {stack_blocks: 150}
    seed: 6
    from_skill: move down
    max_seconds: 4
    grasp_offset: 0.012
    block_region: [0.34, 0.565, -0.16, 0.18]
  - group: wide_grasp_yaw
    tasks: {pick_block: 200}
    seed: 5
    from_skill: yaw
    max_seconds: 3
    action_noise: 0.02
    block_region: [0.34, 0.565, -0.16, 0.18]
  - group: wide_regrasp
    tasks: {rotate_block: 200}
    seed: 5
    from_skill: close the gripper
    max_seconds: 5
    block_region: [0.34, 0.565, -0.16, 0.18]
  - group: wide_mid
    tasks: {stack_blocks: 200}
    seed: 5
    from_skill: move up
    max_seconds: 3.5
    block_region: [0.34, 0.565, -0.16, 0.18]
  - group: wide_starts                # blocks from a wider region than evaluation's
    tasks: [block_in_bin, pick_block, push_block, rotate_block, stack_blocks, two_blocks_in_bin]
    episodes: 200
    seed: 5
    max_seconds: 2
    block_region: [0.34, 0.565, -0.16, 0.18]
