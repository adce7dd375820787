recipe: configs/data/probe.yaml
description: 'Labelled demonstrations no training recipe holds (seed 50), for the
  measurements made on demonstration frames rather than in closed loop: the router''s
  agreement and NMI with the expert''s skills, and the linear skill probe (sdp-drake
  diagnose skill-probe), on the same frames for every policy compared.'
jobs:
- group: demos
  task: block_in_bin
  episodes: 10
  seed: 50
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
  episodes: 10
  seed: 50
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
  episodes: 10
  seed: 50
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
  episodes: 10
  seed: 50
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
  episodes: 10
  seed: 50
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
  episodes: 10
  seed: 50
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
  episodes: 10
  seed: 50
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
  episodes: 10
  seed: 50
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
  episodes: 10
  seed: 50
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
