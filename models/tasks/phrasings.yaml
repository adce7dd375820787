# Training phrasings: more ways to say each task than tasks.yaml's templates. Collection with
# `randomize: {phrasings: true}` draws an episode's instruction from tasks.yaml's templates and
# these together. {role} becomes the colour word of the block bound to that role, {side} the
# drawn side. The evaluation never uses these (its held-out phrasings are in
# phrasings_heldout.yaml, written before any policy trained on this bank).
pick_block: ["pick the {block} block up", "raise the {block} block", "take the {block} block off the table",
             "lift up the {block} block", "get the {block} block and lift it", "hold the {block} block in the air"]
block_in_bin: ["move the {block} block into the bin", "put the {block} block into the grey bin",
               "throw the {block} block in the bin", "the {block} block goes in the bin",
               "drop the {block} block into the bin", "carry the {block} block to the bin"]
stack_blocks: ["set the {block} block on the {base} block", "put the {block} block onto the {base} block",
               "stack {block} on {base}", "place the {block} block on top of the {base} block",
               "the {block} block goes on top of the {base} block", "build a tower: the {block} block on the {base} block"]
push_block: ["shove the {block} block to the {side}", "push the {block} block {side}",
             "move the {block} block to the {side} by pushing it", "slide the {block} block to the {side}",
             "push the {block} block towards the {side}", "give the {block} block a push to the {side}"]
rotate_block: ["rotate the {block} block in place", "spin the {block} block", "turn the {block} block",
               "rotate the {block} block by forty-five degrees", "twist the {block} block in place",
               "give the {block} block a quarter turn"]
open_drawer: ["open the drawer up", "pull out the drawer", "pull the drawer out", "open up the drawer",
              "draw the drawer open", "get the drawer open"]
close_drawer: ["shut the drawer", "push the drawer closed", "close the drawer up", "push in the drawer",
               "slide the drawer shut", "make the drawer closed"]
block_in_drawer: ["open the drawer, then put the {block} block inside", "put the {block} block into the drawer after opening it",
                  "open the drawer and place the {block} block in it", "pull the drawer open and drop the {block} block in",
                  "first open the drawer, then put the {block} block in the drawer", "store the {block} block in the drawer"]
two_blocks_in_bin: ["put both the {block} and the {block2} block in the bin", "move the {block} block and the {block2} block into the bin",
                    "drop the {block} block and then the {block2} block in the bin", "the {block} and {block2} blocks go in the bin",
                    "place the {block} block and the {block2} block into the grey bin", "put the {block} block in the bin, then the {block2} block"]
