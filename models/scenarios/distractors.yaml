# Visual generalisation, distractors: the default station plus two objects absent from the
# training scenes (a purple block and an orange cylinder). They take part in no task; at each
# reset the evaluator places them at random on the table, at least 9 cm from every block and
# clear of a pushed block's path (systems/evaluate.py). The poses below are only defaults.
time_step: 0.004
policy_period: 0.1
controller_period: 0.01
chunk_size: 10
arm_base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 180.0]}
cameras:
  - name: static
    parent: world
    pose: {xyz: [0.92, 0.03, 0.58], look_at: [0.40, 0.03, 0.0]}
    width: 128
    height: 128
    fov_y_deg: 62.0
  - name: wrist
    parent: gripper_palm
    pose: {xyz: [-0.075, 0.0, 0.02], rpy_deg: [0.0, 22.0, 90.0]}
    width: 128
    height: 128
    fov_y_deg: 75.0
objects:
  - {name: red_block, file: "package://sdp_drake_models/objects/red_block.sdf", pose: {xyz: [0.45, 0.0, 0.0225]}}
  - {name: green_block, file: "package://sdp_drake_models/objects/green_block.sdf", pose: {xyz: [0.45, 0.1, 0.0225]}}
  - {name: blue_block, file: "package://sdp_drake_models/objects/blue_block.sdf", pose: {xyz: [0.55, 0.0, 0.0225]}}
  - {name: yellow_block, file: "package://sdp_drake_models/objects/yellow_block.sdf", pose: {xyz: [0.55, 0.1, 0.0225]}}
  - {name: bin, file: "package://sdp_drake_models/objects/bin.sdf", fixed: true, pose: {xyz: [0.42, -0.32, 0.0]}}
  - {name: plate, file: "package://sdp_drake_models/objects/plate.sdf", fixed: true, pose: {xyz: [0.66, -0.2, 0.0]}}
  - {name: drawer_cabinet, file: "package://sdp_drake_models/objects/drawer_cabinet.sdf", fixed: true, pose: {xyz: [0.58, 0.36, 0.0]}}
  - {name: purple_block, file: "package://sdp_drake_models/objects/purple_block.sdf", pose: {xyz: [0.34, -0.16, 0.0226]}}
  - {name: orange_cylinder, file: "package://sdp_drake_models/objects/orange_cylinder.sdf", pose: {xyz: [0.64, 0.18, 0.0251]}}
