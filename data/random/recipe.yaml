recipe: configs/data/random.yaml
description: 'Randomised scenes beside configs/data/sdp.yaml, so that appearance and
  wording stop mattering: every episode paints the blocks from an 8-colour palette
  (named so in its instruction; purple and orange stay held out for evaluation), adds
  distractor objects, moves the static camera by up to 3 cm and 3 degrees, varies
  the light and the table colour, and draws its instruction from a bank of phrasings
  larger than the evaluation''s (systems/randomize.py).'
jobs:
- group: demos
  task: block_in_bin
  episodes: 30
  seed: 20
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: demos
  task: block_in_drawer
  episodes: 30
  seed: 20
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: demos
  task: close_drawer
  episodes: 30
  seed: 20
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: demos
  task: open_drawer
  episodes: 30
  seed: 20
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: demos
  task: pick_block
  episodes: 30
  seed: 20
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: demos
  task: push_block
  episodes: 30
  seed: 20
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: demos
  task: rotate_block
  episodes: 30
  seed: 20
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: demos
  task: stack_blocks
  episodes: 30
  seed: 20
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: demos
  task: two_blocks_in_bin
  episodes: 30
  seed: 20
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: null
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: noise
  task: block_in_bin
  episodes: 40
  seed: 21
  action_noise: 0.02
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
  excursions: 0
  after_tasks: 0
- group: noise
  task: block_in_drawer
  episodes: 20
  seed: 21
  action_noise: 0.02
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
  excursions: 0
  after_tasks: 0
- group: noise
  task: close_drawer
  episodes: 20
  seed: 21
  action_noise: 0.02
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
  excursions: 0
  after_tasks: 0
- group: noise
  task: open_drawer
  episodes: 20
  seed: 21
  action_noise: 0.02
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
  excursions: 0
  after_tasks: 0
- group: noise
  task: pick_block
  episodes: 40
  seed: 21
  action_noise: 0.02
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
  excursions: 0
  after_tasks: 0
- group: noise
  task: push_block
  episodes: 40
  seed: 21
  action_noise: 0.02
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
  excursions: 0
  after_tasks: 0
- group: noise
  task: rotate_block
  episodes: 40
  seed: 21
  action_noise: 0.02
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
  excursions: 0
  after_tasks: 0
- group: noise
  task: stack_blocks
  episodes: 40
  seed: 21
  action_noise: 0.02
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
  excursions: 0
  after_tasks: 0
- group: noise
  task: two_blocks_in_bin
  episodes: 20
  seed: 21
  action_noise: 0.02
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
  excursions: 0
  after_tasks: 0
- group: starts
  task: block_in_bin
  episodes: 200
  seed: 22
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 3
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: starts
  task: pick_block
  episodes: 200
  seed: 22
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 3
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: starts
  task: push_block
  episodes: 200
  seed: 22
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 3
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: starts
  task: rotate_block
  episodes: 200
  seed: 22
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 3
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: starts
  task: stack_blocks
  episodes: 200
  seed: 22
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 3
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: starts
  task: two_blocks_in_bin
  episodes: 200
  seed: 22
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 2.0
  from_skill: null
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 3
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: grasp_yaw
  task: pick_block
  episodes: 150
  seed: 23
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: 3.0
  from_skill: yaw
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: grasp_yaw
  task: block_in_bin
  episodes: 100
  seed: 23
  action_noise: 0.02
  grasp_offset: 0.0
  max_seconds: 3.0
  from_skill: yaw
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
- group: mid
  task: stack_blocks
  episodes: 150
  seed: 24
  action_noise: 0.0
  grasp_offset: 0.0
  max_seconds: 3.5
  from_skill: move up
  skill_onset: 1
  block_region: null
  scenario: null
  randomize:
    colours: true
    distractors: 2
    camera_jitter_m: 0.03
    camera_jitter_deg: 3.0
    lighting: true
    phrasings: true
  excursions: 0
  after_tasks: 0
