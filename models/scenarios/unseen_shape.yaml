# Visual generalisation, unseen shape: the default station with the red block replaced by an
# orange cylinder, a colour and a shape absent from the training scenes. The evaluator makes the
# cylinder the task's block (role `block`) in every task that has one, and the instruction names
# it ("the orange cylinder"; systems/evaluate.py). Do not collect training data with this scene.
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
  - {name: orange_cylinder, file: "package://sdp_drake_models/objects/orange_cylinder.sdf", pose: {xyz: [0.45, 0.0, 0.0251]}}
  - {name: green_block, file: "package://sdp_drake_models/objects/green_block.sdf", pose: {xyz: [0.45, 0.1, 0.0225]}}
  - {name: blue_block, file: "package://sdp_drake_models/objects/blue_block.sdf", pose: {xyz: [0.55, 0.0, 0.0225]}}
  - {name: yellow_block, file: "package://sdp_drake_models/objects/yellow_block.sdf", pose: {xyz: [0.55, 0.1, 0.0225]}}
  - {name: bin, file: "package://sdp_drake_models/objects/bin.sdf", fixed: true, pose: {xyz: [0.42, -0.32, 0.0]}}
  - {name: plate, file: "package://sdp_drake_models/objects/plate.sdf", fixed: true, pose: {xyz: [0.66, -0.2, 0.0]}}
  - {name: drawer_cabinet, file: "package://sdp_drake_models/objects/drawer_cabinet.sdf", fixed: true, pose: {xyz: [0.58, 0.36, 0.0]}}
