recipe: configs/data/excursions_2s.yaml
description: configs/data/excursions.yaml with each excursion and its way back lasting
  2 s in place of one chunk (1 s), going twice as far at the same speed; the same
  seed draws the same excursions at the same points of the same episodes. In a 1 s
  excursion a chunk that starts k ticks in runs k ticks into the way back, so 55%
  of the excursions' labelled chunks are their skill (34% of "move up"); in a 2 s
  one every chunk that starts in its first second is the skill (tests/systems/test_excursions.py,
  docs/skills.md).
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
  excursion_seconds: 2.0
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
  excursion_seconds: 2.0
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
  excursion_seconds: 2.0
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
  excursion_seconds: 2.0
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
  excursion_seconds: 2.0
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
  excursion_seconds: 2.0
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
  excursion_seconds: 2.0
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
  excursion_seconds: 2.0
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
  excursion_seconds: 2.0
  after_tasks: 0
