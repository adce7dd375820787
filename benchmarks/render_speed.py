"""Frames rendered from state files a second, with each render engine, in one run.

``sdp-drake render`` runs once per engine and path in its own process (a process builds one kind
of engine: systems/renderer.py), on the same state files (or folders of them) with the same
workers, VTK first. Prints one JSON object as its last line: per engine the wall seconds (summed
over the paths) and ticks a second, the ratio (gl / vtk ticks a second) where both ran, and the
mean absolute difference of their first static frames (0-255).

    python benchmarks/render_speed.py data/chains/after1/open_drawer.hdf5 [--workers 2]
    python benchmarks/render_speed.py data/sdp data/random data/excursions data/chains --engines gl  # the recipes, whole

``--against DIR`` also renders the file on VTK with the checkout at DIR (a git worktree of an
earlier commit, with ``sdp_drake/systems`` and ``sdp_drake/models`` linked to its ``systems`` and
``models`` as the editable install maps them), and ``--rounds`` repeats every render in turn;
``ratio_vs_against`` is this checkout's VTK ticks a second over DIR's, from the best round each.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", type=Path, nargs="+", help="state files, or folders of them")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--engines", nargs="+", choices=("vtk", "gl"), default=["vtk", "gl"])
    parser.add_argument("--against", type=Path, default=None, help="another checkout to render with (VTK)")
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args()
    runs = {engine: (engine, None) for engine in ("vtk", "gl") if engine in args.engines}
    if args.against is not None:
        if "vtk" not in runs:
            sys.exit("--against compares VTK renders: keep vtk among --engines")
        missing = [p for p in ("systems", "models") if not (args.against / "sdp_drake" / p).exists()]
        if missing:
            sys.exit(f"{args.against} has no sdp_drake/{missing[0]}: link it, e.g. "
                     f"ln -s ../{missing[0]} {args.against}/sdp_drake/{missing[0]}")
        runs["vtk_against"] = ("vtk", args.against.resolve())

    import numpy as np

    from sdp_drake.demos import read_demos
    from sdp_drake.state_files import state_file_lengths
    from sdp_drake.systems.render import state_files_under

    files = [f for p in args.paths for f in state_files_under(p)]
    ticks = sum(sum(state_file_lengths(f)) for f in files)
    result: dict = {"paths": [p.as_posix() for p in args.paths], "files": len(files), "ticks": ticks,
                    "workers": args.workers, "rounds": args.rounds}
    walls: dict[str, list[float]] = {name: [] for name in runs}
    frames = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for name, (engine, tree) in runs.items():
                env = dict(os.environ, PYTHONPATH=str(tree)) if tree else None
                outs = [Path(tmp) / f"{name}_{r}_{i}{'.hdf5' if p.is_file() else ''}" for i, p in enumerate(args.paths)]
                start = time.perf_counter()
                for path, out in zip(args.paths, outs):
                    path_start = time.perf_counter()
                    subprocess.run([sys.executable, *(["-P"] if tree else []), "-m", "sdp_drake.cli", "render",
                                    str(path.resolve()), "--out", str(out), "--workers", str(args.workers),
                                    "--renderer", engine, "--no-progress"], check=True, capture_output=True, env=env,
                                   cwd=tree)
                    print(name, r, path.as_posix(), round(time.perf_counter() - path_start, 1), flush=True)
                walls[name].append(time.perf_counter() - start)
                first_file = outs[0] if outs[0].is_file() else min(outs[0].rglob("*.hdf5"))
                first = next(read_demos(first_file, ("agentview_rgb", "eye_in_hand_rgb"))).obs  # its first episode
                frames[name] = np.stack([first["agentview_rgb"], first["eye_in_hand_rgb"]]).astype(int)
                for out in outs:
                    if out.is_file():
                        out.unlink()
                    else:
                        shutil.rmtree(out)
                print(name, r, round(walls[name][-1], 1), flush=True)
    for name, w in walls.items():
        result[name] = {"wall_s": [round(x, 1) for x in w], "ticks_per_s": round(ticks / min(w), 1)}
    if "vtk" in runs and "gl" in runs:
        result["ratio"] = round(result["gl"]["ticks_per_s"] / result["vtk"]["ticks_per_s"], 2)
        result["first_frame_mean_abs_difference"] = round(float(np.abs(frames["gl"][0, 0] - frames["vtk"][0, 0]).mean()), 3)
    if "vtk_against" in runs:
        result["ratio_vs_against"] = round(result["vtk"]["ticks_per_s"] / result["vtk_against"]["ticks_per_s"], 2)
        result["same_first_episode_as_against"] = bool(np.array_equal(frames["vtk"], frames["vtk_against"]))
    print(json.dumps(result))


if __name__ == "__main__":
    main()
