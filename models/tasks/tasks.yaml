# The tasks, as data. Each names
#   roles:        placeholders bound at reset to distinct blocks, chosen at random from `blocks`
#   choices:      other random words (e.g. a side), each drawn uniformly from its list
#   instructions: phrasings; {role} becomes the block's colour, {choice} the drawn word
#   drawer:       range [lo, hi] (m) of the drawer's initial opening
#   success:      a predicate of the plant state (systems/tasks.py) and its parameters
#   expert:       the scripted expert's plan (systems/expert.py)
# Blocks are placed at random (uniform in `block_region`, yaw in [-45, 45] deg, 9 cm apart).
block_region: [0.36, 0.56, -0.13, 0.15]   # x_min, x_max, y_min, y_max (m, world); the table ends at x = 0.6
blocks: [red_block, green_block, blue_block, yellow_block]
tasks:
  - name: pick_block
    instructions: ["pick up the {block} block", "lift the {block} block", "grab the {block} block and hold it up"]
    roles: [block]
    success: {predicate: lifted, params: {min_height: 0.08}}
    expert: pick
    time_limit: 20.0
  - name: block_in_bin
    instructions: ["put the {block} block in the bin", "place the {block} block into the bin", "drop the {block} block in the grey bin"]
    roles: [block]
    success: {predicate: in_bin, params: {}}
    expert: block_in_bin
    time_limit: 30.0
  - name: stack_blocks
    instructions: ["stack the {block} block on the {base} block", "put the {block} block on top of the {base} block", "place the {block} block onto the {base} block"]
    roles: [block, base]
    success: {predicate: stacked, params: {}}
    expert: stack
    time_limit: 30.0
  - name: push_block
    instructions: ["push the {block} block to the {side}", "slide the {block} block {side}wards", "nudge the {block} block to the {side}"]
    roles: [block]
    choices: {side: [left, right]}
    success: {predicate: pushed, params: {distance: 0.07}}
    expert: push
    time_limit: 25.0
  - name: rotate_block
    instructions: ["rotate the {block} block", "turn the {block} block in place", "twist the {block} block by 45 degrees"]
    roles: [block]
    success: {predicate: rotated, params: {angle_deg: 45.0, tolerance_deg: 15.0, max_shift: 0.04}}
    expert: rotate
    time_limit: 25.0
  - name: open_drawer
    instructions: ["open the drawer", "pull the drawer open", "slide the drawer out"]
    success: {predicate: drawer_open, params: {min_opening: 0.11}}
    expert: open_drawer
    time_limit: 25.0
  - name: close_drawer
    instructions: ["close the drawer", "push the drawer shut", "slide the drawer closed"]
    drawer: [0.12, 0.16]
    success: {predicate: drawer_closed, params: {max_opening: 0.02}}
    expert: close_drawer
    time_limit: 20.0
  - name: block_in_drawer
    long_horizon: true
    instructions: ["open the drawer and put the {block} block in it", "pull the drawer open, then place the {block} block inside", "put the {block} block in the drawer after opening it"]
    roles: [block]
    success: {predicate: in_drawer, params: {}}
    expert: block_in_drawer
    time_limit: 50.0
  - name: two_blocks_in_bin
    long_horizon: true
    instructions: ["put the {block} block and the {block2} block in the bin", "place the {block} and {block2} blocks into the bin", "drop both the {block} block and the {block2} block in the bin"]
    roles: [block, block2]
    success: {predicate: in_bin, params: {}}
    expert: two_in_bin
    time_limit: 55.0
