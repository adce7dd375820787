recipe: configs/data/chains.yaml
description: 'Episodes that start where a chain of tasks left the scene, as `sdp-drake
  eval --chains` runs them: the arm where the last task ended instead of at home,
  the drawer open or closed and the blocks in the bin or stacked as they were left.
  Whole successful expert episodes of each chainable task after one and after two
  chained tasks drawn from the episode''s seed (systems/chains.py). Without them the
  policy meets such a start only in evaluation: the shipped sdp_default solves 6 of
  8 first subtasks and 1 of 6 later ones (results/current/sdp_default/chains).'
jobs:
- group: after1
  task: open_drawer
  episodes: 50
  seed: 40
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
  after_tasks: 1
- group: after1
  task: close_drawer
  episodes: 50
  seed: 40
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
  after_tasks: 1
- group: after1
  task: push_block
  episodes: 50
  seed: 40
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
  after_tasks: 1
- group: after1
  task: rotate_block
  episodes: 50
  seed: 40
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
  after_tasks: 1
- group: after1
  task: block_in_bin
  episodes: 50
  seed: 40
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
  after_tasks: 1
- group: after1
  task: stack_blocks
  episodes: 50
  seed: 40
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
  after_tasks: 1
- group: after2
  task: open_drawer
  episodes: 30
  seed: 41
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
  after_tasks: 2
- group: after2
  task: close_drawer
  episodes: 30
  seed: 41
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
  after_tasks: 2
- group: after2
  task: push_block
  episodes: 30
  seed: 41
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
  after_tasks: 2
- group: after2
  task: rotate_block
  episodes: 30
  seed: 41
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
  after_tasks: 2
- group: after2
  task: block_in_bin
  episodes: 30
  seed: 41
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
  after_tasks: 2
- group: after2
  task: stack_blocks
  episodes: 30
  seed: 41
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
  after_tasks: 2
