"""The 8 primitive skills of the paper, in the paper's order.

The index of a skill in :data:`SKILLS` is its id everywhere: in the expert's
ground-truth labels, the router's scores and the HDF5 files.
"""

SKILLS: tuple[str, ...] = (
    "roll",
    "yaw",
    "open the gripper",
    "move up",
    "translate",
    "close the gripper",
    "move down",
    "rotate",
)
NUM_SKILLS = len(SKILLS)
SKILL_INDEX: dict[str, int] = {name: i for i, name in enumerate(SKILLS)}
