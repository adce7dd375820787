"""Which tasks chain in one scene without a reset (CALVIN-style), Drake-free: recipes check
``after_tasks`` against it, and :mod:`sdp_drake.systems.chains` draws chains from it."""

from __future__ import annotations

CHAIN_LENGTH = 5
# pick_block leaves the block in the hand; block_in_drawer and two_blocks_in_bin are chains of their own.
CHAIN_TASKS: tuple[str, ...] = ("open_drawer", "close_drawer", "push_block", "rotate_block", "block_in_bin",
                                "stack_blocks")
