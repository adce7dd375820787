"""Where rendering a state file's episode goes, one worker: building its scene's station (as
``sdp-drake render`` builds it, inside a closed loop), the new engine's first tick, and each
later tick (both cameras, VTK unless ``SDP_DRAKE_RENDERER=gl``). A randomised file builds a
station an episode; a one-scene file builds one a worker, so there only the ticks recur.

    python benchmarks/render_scene_cost.py data/random/starts/push_block.hdf5 [--episodes 6]

Prints a line per episode, then one JSON object as its last line: the medians in seconds, and
the share of an episode's time that building and the first tick take.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", type=Path, help="a state file")
    parser.add_argument("--episodes", type=int, default=6, help="its first N episodes (default 6)")
    args = parser.parse_args()

    from sdp_drake.state_files import read_state_demos
    from sdp_drake.systems.frame_hold import render_images
    from sdp_drake.systems.render import CAMERA_PORTS, SceneRenderer

    demos = list(read_state_demos(args.path))[: args.episodes]
    if not demos:
        raise SystemExit(f"{args.path} holds no episode")
    SceneRenderer(str(demos[0].attrs["scene"]))  # imports and first-use caches: not an episode's cost
    build, first, tick = [], [], []
    for demo in demos:
        start = time.perf_counter()
        renderer = SceneRenderer(str(demo.attrs["scene"]))
        build.append(time.perf_counter() - start)
        station = renderer.loop.station
        sensors = [station.frame_holds[port].sensor for port in CAMERA_PORTS.values()]
        times = []
        for q in demo.arrays["render_positions"]:
            start = time.perf_counter()
            render_images(station, sensors, q)
            times.append(time.perf_counter() - start)
        first.append(times[0])
        tick += times[1:]
        print(f"episode {demo.index}: build {build[-1]:.3f} s, first tick {times[0]:.3f} s, "
              f"{len(times) - 1} more ticks at {statistics.median(times[1:] or [0.0]) * 1e3:.1f} ms")
    ticks = statistics.mean(len(d.arrays["render_positions"]) for d in demos)
    medians = {"build_s": statistics.median(build), "first_tick_s": statistics.median(first),
               "tick_s": statistics.median(tick) if tick else None}
    episode_s = medians["build_s"] + medians["first_tick_s"] + (ticks - 1) * (medians["tick_s"] or 0.0)
    print(json.dumps({"file": str(args.path), "episodes": len(demos), "ticks_per_episode": ticks, **medians,
                      "build_and_first_share": (medians["build_s"] + medians["first_tick_s"]) / episode_s}))


if __name__ == "__main__":
    main()
