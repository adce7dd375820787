"""SdpPolicy in the station: layout checks, one inference per consumed chunk, skill override."""

import numpy as np
import pytest

from sdp_drake.policy.config import make_config
from sdp_drake.policy.model import SdpModel
from sdp_drake.systems.rollout import build_closed_loop, run_episode
from sdp_drake.systems.sdp_policy import PolicyLayoutError, SdpPolicy, sdp_policy_factory
from sdp_drake.systems.tasks import load_task, sample_instance

# An untrained policy commands targets out of reach; the controller's warnings are expected.
pytestmark = pytest.mark.filterwarnings("ignore::sdp_drake.systems.controller.ControllerWarning")


def tiny(proprio_dim=8, **overrides):
    return SdpModel(make_config("tiny", "sdp", **overrides), proprio_dim).eval()


def test_layout_mismatches_are_named():
    with pytest.raises(PolicyLayoutError, match="proprioception"):
        SdpPolicy(tiny(proprio_dim=9), chunk_size=10, period=0.1)
    with pytest.raises(PolicyLayoutError, match="action chunks of 5"):
        SdpPolicy(tiny(chunk_size=5), chunk_size=10, period=0.1)


@pytest.mark.parametrize("override", [-1, 3])
def test_closed_loop_one_inference_per_chunk(override):
    loop = build_closed_loop(policy_factory=sdp_policy_factory(tiny(), seed=1), skill_override=override)
    inst = sample_instance(load_task("pick_block"), seed=0)
    result = run_episode(loop, inst, time_limit=1.5)
    ctx = loop.simulator.get_context()
    policy = loop.policy
    status = loop.station.diagram.GetOutputPort("controller_status").Eval(
        loop.station.diagram.GetMyContextFromRoot(ctx))
    chunk_id = policy.GetOutputPort("chunk_id").Eval(policy.GetMyContextFromRoot(ctx))[0]
    # every inference produced a chunk with a new id, and the controller saw them in order
    assert len(policy.inference_times) == chunk_id >= 1
    assert status[1] in (chunk_id, chunk_id - 1)
    scores = policy.GetOutputPort("skill_scores").Eval(policy.GetMyContextFromRoot(ctx))
    assert scores.sum() == pytest.approx(1.0, abs=1e-5) and np.all(scores >= 0)
    skills = {int(r["skill"][0]) for r in result.rows[1:]}
    assert skills <= set(range(8))
    if override >= 0:
        assert skills == {override}


def test_wrong_image_size_is_reported():
    loop = build_closed_loop(policy_factory=lambda st: SdpPolicy(tiny(), 10, 0.1, image_size=(64, 64)))
    with pytest.raises(Exception, match="static_rgb is 128x128"):
        run_episode(loop, sample_instance(load_task("pick_block"), 0), time_limit=0.3)


def test_override_from_a_time_and_recorded_scores():
    loop = build_closed_loop(policy_factory=sdp_policy_factory(tiny(), seed=1))
    inst = sample_instance(load_task("pick_block"), seed=0)
    free = run_episode(loop, inst, time_limit=2.0)
    free_skills = [int(r["skill"][0]) for r in free.rows]
    forced_skill = next(s for s in range(8) if s not in free_skills[1:])  # one the router did not choose
    forced = run_episode(loop, inst, time_limit=2.0, override=(1.0, forced_skill))
    skills = [int(r["skill"][0]) for r in forced.rows]
    t_switch = next(i for i, s in enumerate(skills) if s == forced_skill) * loop.station.scenario.policy_period
    # same seed, same rollout until the override; the first chunk computed after 1.0 s obeys it
    assert skills[:10] == free_skills[:10]
    assert 1.0 <= t_switch <= 2.0 and set(skills[round(t_switch / 0.1):]) == {forced_skill}
    # the recorder keeps the router's scores; unforced, the reported skill is their argmax
    for row in free.rows[1:]:
        assert row["skill_scores"].sum() == pytest.approx(1.0, abs=1e-5)
        assert int(row["skill"][0]) == int(np.argmax(row["skill_scores"]))
    # the next episode starts unforced again (the override is reset with the context)
    again = run_episode(loop, inst, time_limit=2.0)
    assert [int(r["skill"][0]) for r in again.rows] == free_skills


@pytest.mark.parametrize("steps", [None, 7])
def test_denoise_steps_sets_the_denoiser_calls_per_chunk(steps):
    """--denoise-steps N: each chunk's DDIM sampler evaluates the denoiser N times (None: the
    checkpoint's num_denoise_steps); the VLM still runs once per chunk."""
    model = tiny()
    calls = {"denoise": 0, "observe": 0}  # observe: the VLM pass
    for name in calls:
        inner = getattr(model, name)

        def counted(*args, _inner=inner, _name=name, **kwargs):
            calls[_name] += 1
            return _inner(*args, **kwargs)

        setattr(model, name, counted)
    loop = build_closed_loop(policy_factory=sdp_policy_factory(model, seed=1, denoise_steps=steps))
    run_episode(loop, sample_instance(load_task("pick_block"), seed=0), time_limit=0.5)
    chunks = len(loop.policy.inference_times)
    assert chunks >= 1 and calls["observe"] == chunks
    assert calls["denoise"] == chunks * (steps or model.cfg.model.num_denoise_steps)
    with pytest.raises(ValueError, match="denoise_steps must be >= 1"):
        SdpPolicy(tiny(), 10, 0.1, denoise_steps=0)
