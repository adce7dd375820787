"""Writes sdp_default_first_chunk.npz: the first chunk that the shipped sdp_default predicts in the
main job's episode (``sdp-drake sim --instruction "put the red block in the bin"``, seed 0: one
torch thread, the sampler seeded by the seed, cameras on), pinned for
tests/test_shipped_checkpoints.py::test_the_main_job_repeats_its_stored_run.

Ran once, at commit 6a430e3, whose main job repeats the stored run of
results/current/sdp_default/main_job/seed_0 to the tick. Do not rerun it to make a failing test
pass: a different chunk means that sampling, normalisation, image handling or the station changed.

    python tests/artifacts/make_sdp_default_first_chunk.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def main() -> None:
    import sys

    sys.path.insert(0, str(HERE.parents[1]))
    from tests.test_shipped_checkpoints import first_chunks

    run = first_chunks("sdp_default")
    k = run.model.chunk_size
    np.savez(HERE / "sdp_default_first_chunk.npz", actions=run.actions[:k], skills=run.skills[:k])
    print(run.actions[:k].round(4))


if __name__ == "__main__":
    main()
