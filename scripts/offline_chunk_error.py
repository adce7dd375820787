"""How far a policy's predicted chunk ends from the expert's, on demonstration frames.

For each of the first ``--demos`` demonstrations of an HDF5 file, at 1.5 s (tick 15) and half a
second before the expert closes the gripper, the policy predicts a chunk from the recorded
observation; the distance between its last target position and the expert's is reported
(median, millimetres). Run it on training demonstrations and on fresh ones (``sdp-drake collect
--seed`` other than the training seed) to separate fitting from generalisation::

    python scripts/offline_chunk_error.py --data data/pick_block.hdf5 --checkpoint runs/sdp_ft/policy.safetensors
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.data import load_episodes
from sdp_drake.skills import SKILLS

CLOSE = SKILLS.index("close the gripper")


def chunk_end_errors(checkpoint: str, data: str, demos: int) -> dict[str, float]:
    model = load_policy(checkpoint).eval()
    k = model.chunk_size
    errors: dict[str, list[float]] = {"at_1.5s": [], "before_grasp": []}
    for ep in load_episodes([data], model.cfg)[:demos]:
        for key, t in (("at_1.5s", 15), ("before_grasp", int(np.argmax(ep.skills == CLOSE)) - 5)):
            chunk, _, _ = model.predict_chunk(ep.static[t], ep.wrist[t], ep.proprio[t], ep.instruction,
                                              generator=torch.Generator().manual_seed(0))
            expert = ep.actions[min(t + k - 1, len(ep.actions) - 1)]
            errors[key].append(float(np.linalg.norm(chunk[-1, :3] - expert[:3])))
    return {f"{key}_mm": round(1000 * float(np.median(v)), 1) for key, v in errors.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True)
    p.add_argument("--checkpoint", required=True, nargs="+")
    p.add_argument("--demos", type=int, default=12)
    args = p.parse_args()
    torch.set_num_threads(1)
    results = {c: chunk_end_errors(c, args.data, args.demos) for c in args.checkpoint}
    print(json.dumps(results))


if __name__ == "__main__":
    main()
