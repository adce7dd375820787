"""Frames rendered from a state file a second, with each render engine, in one run.

``sdp-drake render`` runs once per engine in its own process (a process builds one kind of
engine: systems/renderer.py), on the same state file with the same workers, VTK first. Prints one
JSON object as its last line: per engine the wall seconds and ticks a second, the ratio
(gl / vtk ticks a second), and the mean absolute difference of their first static frames (0-255).

    python benchmarks/render_speed.py data/chains/after1/open_drawer.hdf5 [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("state_file", type=Path)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()

    import numpy as np

    from sdp_drake.demos import read_demos
    from sdp_drake.state_files import state_file_lengths

    ticks = sum(state_file_lengths(args.state_file))
    result: dict = {"state_file": args.state_file.as_posix(), "ticks": ticks, "workers": args.workers}
    frames = {}
    with tempfile.TemporaryDirectory() as tmp:
        for engine in ("vtk", "gl"):
            out = Path(tmp) / f"{engine}.hdf5"
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "sdp_drake.cli", "render", str(args.state_file), "--out", str(out),
                            "--workers", str(args.workers), "--renderer", engine, "--no-progress"], check=True,
                           capture_output=True)
            wall = time.perf_counter() - start
            result[engine] = {"wall_s": round(wall, 1), "ticks_per_s": round(ticks / wall, 1)}
            frames[engine] = next(read_demos(out, ("agentview_rgb",))).obs["agentview_rgb"][0].astype(int)
            print(engine, result[engine], flush=True)
    result["ratio"] = round(result["gl"]["ticks_per_s"] / result["vtk"]["ticks_per_s"], 2)
    result["first_frame_mean_abs_difference"] = round(float(np.abs(frames["gl"] - frames["vtk"]).mean()), 3)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
