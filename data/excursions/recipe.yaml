recipe: configs/data/excursions.yaml
description: 'Every skill executed from states all along the tasks, so that forcing
  a skill steers the arm anywhere: whole expert episodes into which the expert inserts
  three single skills, each from where the arm is at a point its plan allows (free
  space, carrying a lifted block; at an object, as at a grasp, a lift or the gripper),
  lasting at least a chunk and then undone (systems/excursions.py). Their ticks are
  marked in the file (forced_skills); training conditions the denoiser on the skill
  executed there and leaves them out of the router''s labels. The scenes are randomised
  as in configs/data/random.yaml.'
jobs:
- group: excursions
  task: block_in_bin
  episodes: 40
  seed: 30
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 1
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 3
  after_tasks: 0
- group: excursions
  task: block_in_drawer
  episodes: 40
  seed: 30
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 1
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 3
  after_tasks: 0
- group: excursions
  task: close_drawer
  episodes: 40
  seed: 30
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 1
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 3
  after_tasks: 0
- group: excursions
  task: open_drawer
  episodes: 40
  seed: 30
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 1
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 3
  after_tasks: 0
- group: excursions
  task: pick_block
  episodes: 40
  seed: 30
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 1
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 3
  after_tasks: 0
- group: excursions
  task: push_block
  episodes: 40
  seed: 30
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 1
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 3
  after_tasks: 0
- group: excursions
  task: rotate_block
  episodes: 40
  seed: 30
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 1
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 3
  after_tasks: 0
- group: excursions
  task: stack_blocks
  episodes: 40
  seed: 30
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 1
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 3
  after_tasks: 0
- group: excursions
  task: two_blocks_in_bin
  episodes: 40
  seed: 30
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 1
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 3
  after_tasks: 0
