# Visual generalisation, moved camera: the default station with the static camera moved by 4.1 cm
# and its view turned by 5.0 degrees, beyond the 3 cm per axis and 3 degrees of the randomised
# training scenes in angle (systems/scene.py). Do not collect training data with this scene.
time_step: 0.004
policy_period: 0.1
controller_period: 0.01
chunk_size: 10
arm_base: {xyz: [0.0, 0.0, 0.0], rpy_deg: [0.0, 0.0, 180.0]}
cameras:
  - name: static
    parent: world
    pose: {xyz: [0.94, 0.0, 0.6], look_at: [0.443, -0.061, 0.003]}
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
