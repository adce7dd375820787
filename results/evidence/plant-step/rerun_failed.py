"""The expert's two_blocks_in_bin episodes that failed at 8 ms, run at 4 ms and 8 ms (cameras off)."""
import sys
from sdp_drake.systems.rollout import build_closed_loop, run_episode
from sdp_drake.systems.scenario import load_scenario, scenario_with
from sdp_drake.systems.tasks import load_task, sample_instance

seeds = [int(s) for s in sys.argv[1:]]
for step in (0.004, 0.008):
    loop = build_closed_loop(scenario_with(load_scenario(), render_cameras=False, time_step=step))
    for seed in seeds:
        inst = sample_instance(load_task("two_blocks_in_bin"), seed)
        r = run_episode(loop, inst, record=False)
        print(f"time_step {step}: seed {seed} success {r.success} duration {r.duration:.1f}", flush=True)
