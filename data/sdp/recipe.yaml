recipe: configs/data/sdp.yaml
description: 'The demonstrations behind the from-scratch sdp, lcdp and dp policies:
  whole expert episodes of the nine tasks, noise-injected ones, and many short start,
  mid-task and grasp scenes where a policy has to read the blocks'' positions from
  the images (docs/data.md says why each is here).'
jobs:
- group: demos
  task: block_in_bin
  episodes: 30
  seed: 0
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: demos
  task: block_in_drawer
  episodes: 30
  seed: 0
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: demos
  task: close_drawer
  episodes: 30
  seed: 0
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: demos
  task: open_drawer
  episodes: 30
  seed: 0
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: demos
  task: pick_block
  episodes: 30
  seed: 0
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: demos
  task: push_block
  episodes: 30
  seed: 0
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: demos
  task: rotate_block
  episodes: 30
  seed: 0
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: demos
  task: stack_blocks
  episodes: 30
  seed: 0
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: demos
  task: two_blocks_in_bin
  episodes: 30
  seed: 0
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: noise
  task: block_in_bin
  episodes: 60
  seed: 1
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: noise
  task: block_in_drawer
  episodes: 30
  seed: 1
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: noise
  task: close_drawer
  episodes: 30
  seed: 1
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: noise
  task: open_drawer
  episodes: 30
  seed: 1
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: noise
  task: pick_block
  episodes: 60
  seed: 1
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: noise
  task: push_block
  episodes: 60
  seed: 1
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: noise
  task: rotate_block
  episodes: 60
  seed: 1
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: noise
  task: stack_blocks
  episodes: 60
  seed: 1
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: noise
  task: two_blocks_in_bin
  episodes: 30
  seed: 1
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: starts
  task: block_in_bin
  episodes: 400
  seed: 3
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: starts
  task: pick_block
  episodes: 400
  seed: 3
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: starts
  task: push_block
  episodes: 400
  seed: 3
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: starts
  task: rotate_block
  episodes: 400
  seed: 3
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: starts
  task: stack_blocks
  episodes: 400
  seed: 3
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: starts
  task: two_blocks_in_bin
  episodes: 400
  seed: 3
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: mid
  task: stack_blocks
  episodes: 200
  seed: 4
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 3.5
  from_skill: move up
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: mid2
  task: two_blocks_in_bin
  episodes: 200
  seed: 4
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 3.5
  from_skill: move up
  skill_onset: 2
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: drawer_to_block
  task: block_in_drawer
  episodes: 200
  seed: 4
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 4.5
  from_skill: move up
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: grasp_yaw
  task: pick_block
  episodes: 200
  seed: 4
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: 3.0
  from_skill: yaw
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: regrasp
  task: rotate_block
  episodes: 200
  seed: 4
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 5.0
  from_skill: close the gripper
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: offcentre_grasp
  task: block_in_bin
  episodes: 150
  seed: 6
  action_noise: 0.0
  grasp_offset: 0.012
  max_seconds: 4.0
  from_skill: move down
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: offcentre_grasp
  task: pick_block
  episodes: 200
  seed: 6
  action_noise: 0.0
  grasp_offset: 0.012
  max_seconds: 4.0
  from_skill: move down
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: offcentre_regrasp
  task: rotate_block
  episodes: 200
  seed: 6
  action_noise: 0.0
  grasp_offset: 0.012
  max_seconds: 6.0
  from_skill: move down
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: offcentre_stack
  task: stack_blocks
  episodes: 150
  seed: 6
  action_noise: 0.0
  grasp_offset: 0.012
  max_seconds: 4.0
  from_skill: move down
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: wide_grasp_yaw
  task: pick_block
  episodes: 200
  seed: 5
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: 3.0
  from_skill: yaw
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: wide_regrasp
  task: rotate_block
  episodes: 200
  seed: 5
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 5.0
  from_skill: close the gripper
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: wide_mid
  task: stack_blocks
  episodes: 200
  seed: 5
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 3.5
  from_skill: move up
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: wide_starts
  task: block_in_bin
  episodes: 200
  seed: 5
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: wide_starts
  task: pick_block
  episodes: 200
  seed: 5
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: wide_starts
  task: push_block
  episodes: 200
  seed: 5
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: wide_starts
  task: rotate_block
  episodes: 200
  seed: 5
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: wide_starts
  task: stack_blocks
  episodes: 200
  seed: 5
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
- group: wide_starts
  task: two_blocks_in_bin
  episodes: 200
  seed: 5
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region:
  - 0.34
  - 0.565
  - -0.16
  - 0.18
  scenario: null
  randomize:
    colours: false
    distractors: 0
    camera_jitter_m: 0.0
    camera_jitter_deg: 0.0
    lighting: false
    phrasings: false
  excursions: 0
  after_tasks: 0
