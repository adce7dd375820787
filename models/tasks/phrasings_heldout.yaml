# Held-out phrasings for the evaluation scene `--generalization phrasing`: words in neither
# tasks.yaml's templates nor the training bank (phrasings.yaml). Written before any policy was
# trained on the bank, and not to be tuned on. Same placeholders as tasks.yaml.
pick_block: ["elevate the {block} block", "could you hoist the {block} block"]
block_in_bin: ["deposit the {block} block in the container", "dispose of the {block} block in the bin"]
stack_blocks: ["balance the {block} block atop the {base} block", "rest the {block} block upon the {base} block"]
push_block: ["edge the {block} block over to the {side}", "scoot the {block} block to your {side}"]
rotate_block: ["swivel the {block} block", "reorient the {block} block where it lies"]
open_drawer: ["extend the drawer", "yank the drawer open"]
close_drawer: ["retract the drawer", "tuck the drawer back in"]
block_in_drawer: ["stow the {block} block in the drawer once it is open", "unlatch the drawer and tuck the {block} block inside"]
two_blocks_in_bin: ["dispose of the {block} and {block2} blocks in the container", "deposit the {block} block, then the {block2} block, in the bin"]
