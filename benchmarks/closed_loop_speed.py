"""Speed of the closed loop with the SDP policy against the scripted expert, in one run.

Prints one JSON object as its last line:
  rtf_sdp    real-time factor with SdpPolicy (default preset, both cameras at 10 Hz)
  rtf_expert the same loop with the scripted expert
  policy_ms  mean inference time per chunk inside the loop
Target on the 2-core development machine: rtf_sdp >= 1.

    python benchmarks/closed_loop_speed.py [--checkpoint C] [--seconds 10]

Without a checkpoint it uses the shipped one, or random default-preset weights when none is
shipped: inference costs the same either way (the rollout's outcome is not what is measured).
"""

import argparse
import json
import time

import numpy as np


def main() -> None:
    from sdp_drake.policy.config import make_config
    from sdp_drake.policy.model import SdpModel
    from sdp_drake.systems.rollout import build_closed_loop, expert_factory, run_episode
    from sdp_drake.systems.sdp_policy import SHIPPED_CHECKPOINT, sdp_policy_factory
    from sdp_drake.systems.tasks import load_task, sample_instance

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--seconds", type=float, default=10.0, help="simulated seconds per loop")
    ap.add_argument("--task", default="block_in_bin")
    args = ap.parse_args()
    if args.checkpoint:
        policy, weights = args.checkpoint, args.checkpoint
    elif SHIPPED_CHECKPOINT.is_file():
        policy, weights = SHIPPED_CHECKPOINT, "shipped"
    else:
        policy, weights = SdpModel(make_config("default", "sdp"), 8).eval(), "random"
    inst = sample_instance(load_task(args.task), 0)
    result = {}
    for name, factory in (("sdp", sdp_policy_factory(policy)), ("expert", expert_factory)):
        loop = build_closed_loop(policy_factory=factory)
        run_episode(loop, inst, time_limit=0.5, record=False)  # warm-up: renderer, torch kernels
        start = time.perf_counter()
        r = run_episode(loop, inst, time_limit=args.seconds, record=False, stop_on_success=False)
        result[f"rtf_{name}"] = round(r.duration / (time.perf_counter() - start), 2)
        if name == "sdp":
            result["policy_ms"] = round(1e3 * float(np.mean(loop.policy.inference_times)), 1)
            result["chunks"] = len(loop.policy.inference_times)
    result["weights"] = str(weights)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
