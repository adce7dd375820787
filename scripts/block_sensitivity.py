"""Does a policy's target follow the block? A counterfactual test on demonstration states.

For each of the first ``--demos`` demonstrations of a block task, at four ticks (the start,
the arm at its home pose as in every episode; 1.5 s into the approach; the hover, the first
tick of the yaw or gripper opening that follows the approach; half a second before the expert
closes the gripper) the recorded simulator state is restored in the station, the task's block
is moved by ``--step`` metres along world x and y (both signs), both cameras are rendered anew
and the policy predicts a chunk (same sampler seed throughout). The *gain* is how far the
predicted chunk end moves along the block's displacement, divided by the displacement. The
expert's first chunk gives 0.49 (measured here: it ends 15 cm along the approach, whose
direction turns with the block), its hover point 1 (it is placed on the block) and its descent
0 (it descends vertically from the hover it chose, so the demonstrations never correct
sideways there). A policy that ignores where the block appears in the images has gain 0
throughout. Medians over demonstrations and directions::

    python scripts/block_sensitivity.py --data data/pick_block.hdf5 --checkpoint runs/sdp_ft/policy.safetensors

Prints one JSON object: per checkpoint and time, the median gain and the median distance
between the chunk predicted from the re-rendered unmoved scene and from the recorded images
(the renderer reproduces the recording, so this is ~0); and under ``expert`` the reference at
the start, the gain of the expert's first chunk replanned in the simulator with the block moved.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

import numpy as np
import torch
from pydrake.math import RigidTransform

from sdp_drake.demos import load_episode, num_demos
from sdp_drake.policy.checkpoint import load_policy
from sdp_drake.skills import SKILLS
from sdp_drake.systems.rollout import build_closed_loop, run_episode
from sdp_drake.systems.scenario import load_scenario, scenario_with
from sdp_drake.systems.station import build_station, rgb_pixels
from sdp_drake.systems.tasks import load_task, sample_instance

CLOSE = SKILLS.index("close the gripper")
HOVER = [SKILLS.index("yaw"), SKILLS.index("open the gripper")]  # what follows the approach
DIRECTIONS = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])


def demo_instance_and_block(ep) -> tuple:
    """The task instance a demonstration was recorded from (its seed) and the name of its block."""
    instance = sample_instance(load_task(ep.task), ep.seed)
    if "block" not in instance.roles:
        raise ValueError(f"task {ep.task!r} has no block to move")
    return instance, instance.roles["block"]


def moved(X: RigidTransform, offset: np.ndarray) -> RigidTransform:
    """``X`` translated by ``offset`` in the world frame."""
    return RigidTransform(X.rotation(), X.translation() + offset)


class Renderer:
    """The default station's cameras, rendered for a given plant state."""

    def __init__(self) -> None:
        self.station = build_station(load_scenario())
        self.context = self.station.diagram.CreateDefaultContext()
        self.plant = self.station.plant
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.sensors = {name: self.station.diagram.GetSubsystemByName(f"{name}_camera") for name in ("static", "wrist")}

    def images(self, state: np.ndarray, block: str | None = None, offset: np.ndarray | None = None):
        """(static, wrist) RGB images of ``state``, with ``block`` moved by ``offset`` (m)."""
        self.plant.SetPositionsAndVelocities(self.plant_context, state)
        if block is not None:
            body = self.plant.GetBodyByName(block)
            self.plant.SetFreeBodyPose(self.plant_context, body,
                                       moved(self.plant.EvalBodyPoseInWorld(self.plant_context, body), offset))
        out = []
        for sensor in self.sensors.values():
            port = sensor.color_image_output_port()
            out.append(rgb_pixels(port.Eval(sensor.GetMyContextFromRoot(self.context))))
        return out


def expert_start_gains(data: str, demos: int, step: float) -> list[float]:
    """The reference: the gain of the expert's own first chunk, planned anew by the expert in
    the simulator for the demonstration's task instance with the block moved."""
    loop = build_closed_loop(scenario_with(load_scenario(), render_cameras=False))
    context = loop.policy.GetMyContextFromRoot(loop.simulator.get_context())
    found = []
    for i in range(min(demos, num_demos(data))):
        ep = load_episode(data, i)
        instance, block = demo_instance_and_block(ep)
        ends = []
        for offset in [np.zeros(3), *(step * DIRECTIONS)]:
            poses = {**instance.block_poses, block: moved(instance.block_poses[block], offset)}
            run_episode(loop, replace(instance, block_poses=poses), record=False, time_limit=loop.policy.period)
            ends.append(loop.policy.GetOutputPort("action_chunk").Eval(context)[-7:-4].copy())
        found += [float((end - ends[0]) @ d) / step for end, d in zip(ends[1:], DIRECTIONS)]
    return found


def gains(checkpoint: str, data: str, demos: int, step: float, renderer: Renderer) -> dict[str, float]:
    model = load_policy(checkpoint).eval()
    found: dict[str, list[float]] = {}
    for i in range(min(demos, num_demos(data))):
        ep = load_episode(data, i)
        _, block = demo_instance_and_block(ep)
        proprio = np.concatenate([ep.joint_states, ep.gripper_states], 1)
        hover = int(np.argmax(np.isin(ep.skills, HOVER)))  # the arm has stopped above the block
        ticks = (("start", 0), ("at_1.5s", 15), ("hover", hover), ("before_grasp", int(np.argmax(ep.skills == CLOSE)) - 5))
        for key, t in ticks:
            def chunk_end(static: np.ndarray, wrist: np.ndarray) -> np.ndarray:
                chunk, _, _ = model.predict_chunk(static, wrist, proprio[t], ep.instruction,
                                                  generator=torch.Generator().manual_seed(0))
                return chunk[-1, :3]

            recorded = chunk_end(ep.agentview_rgb[t], ep.eye_in_hand_rgb[t])
            base = chunk_end(*renderer.images(ep.states[t]))
            found.setdefault(f"{key}_rerender_mm", []).append(1000 * float(np.linalg.norm(base - recorded)))
            for d in DIRECTIONS:
                moved = chunk_end(*renderer.images(ep.states[t], block, step * d))
                found.setdefault(f"{key}_gain", []).append(float((moved - base) @ d) / step)
    return {key: round(float(np.median(v)), 3) for key, v in found.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True, help="an HDF5 file of a block task (pick_block, block_in_bin, ...)")
    p.add_argument("--checkpoint", required=True, nargs="+")
    p.add_argument("--demos", type=int, default=12)
    p.add_argument("--step", type=float, default=0.02, help="block displacement, m (default 0.02)")
    args = p.parse_args()
    if not 0 < args.step <= 0.1:
        raise SystemExit(f"--step must be in (0, 0.1] m, got {args.step}")
    torch.set_num_threads(1)
    renderer = Renderer()
    results = {"expert": {"start_gain": round(float(np.median(expert_start_gains(args.data, args.demos, args.step))), 3)}}
    results.update({c: gains(c, args.data, args.demos, args.step, renderer) for c in args.checkpoint})
    print(json.dumps(results))


if __name__ == "__main__":
    main()
