"""Speed of the simulated world, on this machine.

Prints one JSON object as its last line:
  rtf_no_cameras  real-time factor of the closed loop with the expert, no cameras
  rtf_cameras     the same with both RGB-D cameras at the policy rate (10 Hz, 128 x 128)
  render_ms       time per rendered RGB frame of one camera (median)
  controller_ms   time per chunk of IK + toppra (median over the expert's chunks)
Targets on the 2-core development machine: rtf_no_cameras >= 3, rtf_cameras >= 1.

    python benchmarks/sim_speed.py [--task block_in_bin] [--seeds 2]
"""

import argparse
import json
import statistics
import time

import numpy as np

from sdp_drake.systems.controller import PathLimits, plan_chunk_trajectory
from sdp_drake.systems.rollout import build_closed_loop, run_episode
from sdp_drake.systems.scenario import load_scenario, scenario_with
from sdp_drake.systems.station import build_station
from sdp_drake.systems.tasks import load_task, sample_instance, set_initial_state


def closed_loop_rtf(render: bool, task: str, seeds: list[int]) -> tuple[float, list]:
    loop = build_closed_loop(scenario_with(load_scenario(), render_cameras=render))
    sim_time = wall = 0.0
    rows = []
    for seed in seeds:
        inst = sample_instance(load_task(task), seed)
        start = time.perf_counter()
        result = run_episode(loop, inst, record=True)
        wall += time.perf_counter() - start
        sim_time += result.duration
        rows.append(result.rows)
    return sim_time / wall, rows


def render_ms(repeats: int = 60) -> float:
    """One camera's RGB frame, re-rendered after moving the arm (so nothing is cached)."""
    station = build_station(load_scenario())
    ctx = station.diagram.CreateDefaultContext()
    plant_ctx = station.plant.GetMyMutableContextFromRoot(ctx)
    inst = sample_instance(load_task("pick_block"), 0)
    home = np.asarray(station.scenario.home_q)
    set_initial_state(station.plant, plant_ctx, inst, home)
    camera = station.diagram.GetSubsystemByName("static_camera")
    cam_ctx = camera.GetMyContextFromRoot(ctx)
    port = camera.color_image_output_port()
    port.Eval(cam_ctx)  # the first frame sets up the renderer
    times = []
    joint = station.plant.GetJointByName("shoulder_pan_joint")
    for i in range(repeats):
        joint.set_angle(plant_ctx, home[0] + 0.01 * (i % 7))
        start = time.perf_counter()
        port.Eval(cam_ctx)
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def controller_ms(rows: list, chunk_size: int = 10) -> float:
    """IK + toppra on the expert's own chunks, from the recorded start states."""
    loop = build_closed_loop(scenario_with(load_scenario(), render_cameras=False))
    controller = loop.station.controller
    limits = PathLimits.from_arm(loop.station.arm)
    times = []
    for episode in rows:
        for i in range(0, len(episode) - chunk_size, chunk_size):
            chunk = np.stack([r["action"] for r in episode[i:i + chunk_size]])
            q = episode[i]["proprioception"]
            q_start = np.r_[q[:6], q[6] + q[7]]
            start = time.perf_counter()
            plan_chunk_trajectory(controller.kinematics, limits, chunk, q_start, min_duration=0.98)
            times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="block_in_bin")
    ap.add_argument("--seeds", type=int, default=2)
    args = ap.parse_args()
    seeds = list(range(args.seeds))
    rtf_no, rows = closed_loop_rtf(False, args.task, seeds)
    rtf_cam, _ = closed_loop_rtf(True, args.task, seeds)
    result = {
        "rtf_no_cameras": round(rtf_no, 2),
        "rtf_cameras": round(rtf_cam, 2),
        "render_ms": round(render_ms(), 2),
        "controller_ms": round(controller_ms(rows), 2),
        "task": args.task,
        "episodes": len(seeds),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
