"""How far a policy's predicted chunk ends from the expert's, on demonstration frames.

For each of the first ``--demos`` demonstrations of an HDF5 file, at the start (the home pose of
every episode), at 1.5 s (tick 15) and half a second before the expert closes the gripper, the
policy predicts a chunk from the recorded observation; the distance between its last target
position and the expert's is reported (median, millimetres). Run it on training demonstrations
and on fresh ones (``sdp-drake collect --seed`` other than the training seed) to separate
fitting from generalisation::

    python scripts/offline_chunk_error.py --data data/pick_block.hdf5 --checkpoint runs/sdp_ft/policy.safetensors

It also reports how much the predicted chunk end moves (median, mm) when one camera's image is
shifted sideways by ``--shift`` pixels, the other unchanged: a policy that places the block
from where it appears in the image must follow such a shift (5 px of the static camera's 128
are about 3 cm on the table), one trained to be invariant to it (random-shift augmentation)
hardly moves.

For a policy trained with the instructed target (``train --instructed-target``) it also reports
``<tick>_target_mm``: how far its target head places the blocks the instruction names from where
they are (median over the named blocks), at the same frames; with ``train --target-yaw`` also
``<tick>_target_yaw_deg``: how far its yaw is from theirs, modulo 90 degrees.

``<tick>_rot_deg`` is the angle between the predicted chunk's last orientation and the expert's
(median, degrees; ``<tick>_rot_over20_pct``: the percentage over 20 degrees). At ``yaw_onset``,
the first tick of the expert's "yaw" skill, that is the grasp-yaw decision: the chunk turns the
jaws towards the block's faces, and a policy that cannot tell which of the 90-degree-symmetric
yaws the expert chose turns them part-way (README, Results). ``--samples K`` draws K chunks per
frame (noise seeds 0..K-1) and ``--denoise-steps`` (``--sigma-range``) sets the sampler's steps
(noise range), to tell a sampler that stops between two modes from a policy that learned only
their mean.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from sdp_drake.actions import action_error
from sdp_drake.cli import add_sampler_arguments
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.policy.data import Episode, instructed_targets, load_episodes
from sdp_drake.skills import SKILLS

CLOSE = SKILLS.index("close the gripper")
YAW = SKILLS.index("yaw")


def shift_image(image: np.ndarray, dx: int) -> np.ndarray:
    """``image`` (H, W, 3) with its content moved ``dx`` pixels right, the edge column repeated."""
    out = np.roll(image, dx, axis=1)
    if dx > 0:
        out[:, :dx] = image[:, :1]
    elif dx < 0:
        out[:, dx:] = image[:, -1:]
    return out


@torch.inference_mode()
def target_errors(model, ep: Episode, t: int) -> tuple[list[float], list[float]]:
    """For each block the instruction names, at tick ``t``: the distance (m) between the target
    head's (x, y) and the block's recorded position, and (with the yaw in the target) the angle
    (degrees, modulo the block's 90-degree symmetry) between the head's yaw and the block's."""
    cond = model.encode(*model.observation_tensors(ep.static[t], ep.wrist[t], ep.proprio[t]), [ep.instruction])
    d = model.cfg.target_slot_dims
    predicted = model.normalizers["target"].unnormalize(cond.target[0].cpu().numpy()).reshape(-1, d)
    yaw4 = None if ep.yaw4 is None else ep.yaw4[t : t + 1]
    truth, named = instructed_targets(ep.aux[t : t + 1], ep.instruction, model.cfg.target_blocks, yaw4)
    truth, named = truth[0].reshape(-1, d), named.reshape(-1, d)[:, 0] > 0
    gaps = np.linalg.norm(predicted[:, :2] - truth[:, :2], axis=1)[named].tolist()
    if d == 2:
        return gaps, []
    turn = np.arctan2(predicted[:, 3], predicted[:, 2]) - np.arctan2(truth[:, 3], truth[:, 2])  # 4 x the yaw gap
    return gaps, (np.degrees(np.abs(np.angle(np.exp(1j * turn)))) / 4)[named].tolist()


def frames(ep: Episode) -> list[tuple[str, int]]:
    """The (name, tick) pairs measured in one episode: the start, 1.5 s, half a second before the
    expert closes the gripper and, where the expert yaws, the first tick of that skill."""
    out = [("start", 0), ("at_1.5s", 15), ("before_grasp", int(np.argmax(ep.skills == CLOSE)) - 5)]
    if (ep.skills == YAW).any():
        out.append(("yaw_onset", int(np.argmax(ep.skills == YAW))))
    return out


def chunk_end_errors(checkpoint: str, data: str, demos: int, shift: int = 5, samples: int = 1,
                     denoise_steps: int | None = None,
                     sigma_range: tuple[float, float] | None = None) -> dict[str, float]:
    """Median errors over the first ``demos`` episodes of ``data`` (and ``samples`` noise seeds
    per frame), keyed ``<tick>_<what>_<unit>``."""
    model = load_policy(checkpoint).eval()
    k = model.chunk_size
    errors: dict[str, list[float]] = {}
    for ep in load_episodes([data], model.cfg)[:demos]:
        for key, t in frames(ep):
            def chunk_end(static: np.ndarray, wrist: np.ndarray, seed: int = 0) -> np.ndarray:
                chunk, _, _ = model.predict_chunk(static, wrist, ep.proprio[t], ep.instruction,
                                                  generator=torch.Generator().manual_seed(seed), steps=denoise_steps,
                                                  sigma_range=sigma_range)
                return chunk[-1]

            expert = ep.actions[min(t + k - 1, len(ep.actions) - 1)]
            ends = [chunk_end(ep.static[t], ep.wrist[t], seed) for seed in range(samples)]
            for end in ends:
                position, angle, _ = action_error(end, expert)
                errors.setdefault(f"{key}_mm", []).append(1000 * position)
                errors.setdefault(f"{key}_rot_deg", []).append(float(np.degrees(angle)))
            end = ends[0]
            if model.target_head is not None:
                gaps, yaws = target_errors(model, ep, t)
                errors.setdefault(f"{key}_target_mm", []).extend(1000 * g for g in gaps)
                if yaws:
                    errors.setdefault(f"{key}_target_yaw_deg", []).extend(yaws)
            for dx in (-shift, shift) if shift else ():
                moved = {"static": chunk_end(shift_image(ep.static[t], dx), ep.wrist[t]),
                         "wrist": chunk_end(ep.static[t], shift_image(ep.wrist[t], dx))}
                for camera, e in moved.items():
                    errors.setdefault(f"{key}_{camera}_shift_mm", []).append(1000 * float(np.linalg.norm(e[:3] - end[:3])))
    out = {key: round(float(np.median(v)), 1) for key, v in errors.items()}
    # a median hides the few scenes next to the grasp yaw's 90-degree jump: count the turns that
    # end more than 20 degrees from the expert's
    out.update({key.replace("_deg", "_over20_pct"): round(100 * float(np.mean(np.array(v) > 20)), 1)
                for key, v in errors.items() if key.endswith("_rot_deg")})
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True)
    p.add_argument("--checkpoint", required=True, nargs="+")
    p.add_argument("--demos", type=int, default=12)
    p.add_argument("--shift", type=int, default=5, help="image shift in pixels for the sensitivity (0: skip)")
    p.add_argument("--samples", type=int, default=1, help="chunks drawn per frame, noise seeds 0..K-1")
    add_sampler_arguments(p)  # --denoise-steps, --sigma-range
    args = p.parse_args()
    if args.samples < 1 or (args.denoise_steps is not None and args.denoise_steps < 1):
        p.error("--samples and --denoise-steps must be >= 1")
    torch.set_num_threads(1)
    results = {c: chunk_end_errors(c, args.data, args.demos, args.shift, args.samples, args.denoise_steps,
                                   args.sigma_range)
               for c in args.checkpoint}
    print(json.dumps(results))


if __name__ == "__main__":
    main()
