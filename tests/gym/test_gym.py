"""The gymnasium environment (sdp_drake.gym) and ``sdp-drake eval --policy``, checked against
gymnasium's own checker and against ``sdp-drake eval`` on the same seeds. Cameras are 32x32
where the policy does not look at them."""

import json
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from sdp_drake.systems.eval_job import EvalJob
from sdp_drake.cli import main
from sdp_drake.gym import ENV_ID, CheckpointPolicy, ExpertPolicy  # (registers the environment)
from sdp_drake.models import MODELS_DIR
from sdp_drake.systems import evaluate as ev
from sdp_drake.systems.controller import ControllerWarning
from sdp_drake.systems.policy_system import resolve_policy
from sdp_drake.systems.scenario import DEFAULT_SCENARIO
from sdp_drake.systems.scene import episode_seed

torch.set_num_threads(1)
SHIPPED = MODELS_DIR / "checkpoints" / "sdp_scratch.safetensors"

# A callable policy in a file of its own, for `eval --policy FILE.py:policy`: it moves the TCP
# to a fixed pose over the table and logs the proprioception of every observation it gets.
POLICY_FILE = '''
import json
from pathlib import Path

import numpy as np

LOG = Path(__file__).with_suffix(".log")
TARGET = np.array([0.45, 0.05, 0.20, 0.0, 0.0, 0.3, 0.06])


def policy(obs):
    assert obs["static_rgb"].dtype == np.uint8 and obs["instruction"]
    with LOG.open("a") as f:
        f.write(json.dumps(obs["proprioception"].tolist()) + "\\n")
    return np.tile(TARGET, (10, 1))
'''


@pytest.fixture(scope="module")
def small_scenario(tmp_path_factory) -> Path:
    """The default scene with 32x32 cameras."""
    text = DEFAULT_SCENARIO.read_text().replace("width: 128", "width: 32").replace("height: 128", "height: 32")
    path = tmp_path_factory.mktemp("scenario") / "small.yaml"
    path.write_text(text)
    return path


def _run(env, policy, obs, max_steps: int | None = None):
    """Step ``policy`` through ``env`` from ``obs``, its reset's; the last step's result and the step count."""
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        steps += 1
        if terminated or truncated or (max_steps is not None and steps >= max_steps):
            return obs, reward, terminated, truncated, info, steps


def test_check_env_and_render():
    env = gymnasium.make(ENV_ID, task="open_drawer", render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ControllerWarning)  # random chunks are mostly out of reach
        check_env(env.unwrapped)
    obs, info = env.reset(seed=4)
    assert obs in env.observation_space and obs["static_rgb"].shape == (128, 128, 3)
    np.testing.assert_array_equal(env.render(), obs["static_rgb"])
    assert env.action_space.shape == (10, 7) and info["task"] == "open_drawer" and not info["is_success"]
    env.close()


def test_expert_through_the_env_scores_as_eval(tmp_path, small_scenario):
    seeds = [0, 1]
    res = ev.evaluate(EvalJob("expert", tasks=["push_block"], episodes=1, seeds=seeds), tmp_path / "eval", progress=False)
    by_seed = {e["seed"]: e for e in res["tasks"]["push_block"]["episodes"]}
    env = gymnasium.make(ENV_ID, task="push_block", scenario=small_scenario)
    expert = ExpertPolicy(env)
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        assert info["instance_seed"] == by_seed[seed]["instance_seed"]
        assert obs["instruction"] == by_seed[seed]["instruction"]
        _, reward, terminated, truncated, info, _ = _run(env, expert, obs)
        assert info["is_success"] == terminated == by_seed[seed]["success"] == (reward == 1.0)
        assert truncated == (not terminated)
        assert info["time_s"] == pytest.approx(by_seed[seed]["duration_s"], abs=1e-6)
    assert sum(e["success"] for e in by_seed.values()) >= 1  # the comparison includes a success
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros((10, 7)))  # the episode is over


def test_eval_policy_scores_a_callable_as_the_env_runs_it(tmp_path, small_scenario):
    file = tmp_path / "my_policy.py"
    file.write_text(POLICY_FILE)
    log = file.with_suffix(".log")
    out = tmp_path / "eval"
    rc = main(["eval", "--policy", f"{file}:policy", "--tasks", "open_drawer", "--episodes", "1", "--seeds", "3",
               "--time-limit", "2", "--scenario", str(small_scenario), "--out", str(out), "--no-progress"])
    assert rc == 0
    res = json.loads((out / "results.json").read_text())
    (episode,) = res["tasks"]["open_drawer"]["episodes"]
    assert res["config"]["policy"] == "callable" and res["config"]["checkpoint"] == f"{file}:policy"
    assert episode["success"] is False and episode["duration_s"] == 2.0
    from_eval = log.read_text().splitlines()
    log.unlink()
    # The same callable through the env, on the same seed: the same observations at the same ticks.
    env = gymnasium.make(ENV_ID, task="open_drawer", scenario=small_scenario, time_limit=2.0)
    obs, _ = env.reset(seed=3)
    _, reward, terminated, truncated, info, steps = _run(env, resolve_policy(f"{file}:policy"), obs)
    assert (reward, terminated, truncated, info["time_s"]) == (0.0, False, True, 2.0)
    from_env = log.read_text().splitlines()
    assert len(from_env) == steps >= 2 and from_env == from_eval
    assert from_env[0] != from_env[-1]  # the arm moved


def test_shipped_checkpoint_as_a_callable_in_eval_and_the_env(tmp_path):
    file = tmp_path / "wrapped.py"
    file.write_text(f"from sdp_drake.gym import CheckpointPolicy\npolicy = CheckpointPolicy({str(SHIPPED)!r})\n")
    reference = f"{file}:policy"
    # eval --policy with the wrapped checkpoint scores as eval --checkpoint does, bit for bit
    states = []
    for spec in (ev.PolicySpec(str(SHIPPED), time_limit=1.2), ev.PolicySpec(reference, time_limit=1.2, policy=reference)):
        record = ev.run_eval_episode(spec, "pick_block", 0, 0)
        assert record["ticks"] == 12 and not record["success"]
        loop = ev.closed_loop(spec)
        states.append(loop.station.diagram.GetOutputPort("plant_state").Eval(
            loop.station.diagram.GetMyContextFromRoot(loop.simulator.get_context())).copy())
    assert np.abs(states[0][:7]).max() > 0 and np.array_equal(states[0], states[1])
    # the same callable through the env, a few chunks
    policy = loop.policy.fn
    assert isinstance(policy, CheckpointPolicy)
    env = gymnasium.make(ENV_ID, task="block_in_bin")
    obs, info = env.reset(seed=7)
    policy.reset(info["instance_seed"])
    obs, reward, terminated, truncated, info, steps = _run(env, policy, obs, max_steps=3)
    assert steps == 3 and obs in env.observation_space and reward in (0.0, 1.0)
    assert isinstance(terminated, bool) and isinstance(truncated, bool) and not truncated
    assert 1.0 <= info["time_s"] <= 3.5 and info["chunk_status"] in (0, 1, 2, 3)


def test_single_action_mode_and_instructions(small_scenario):
    env = gymnasium.make(ENV_ID, scenario=small_scenario, action_mode="action")
    obs, info = env.reset(seed=0, options={"instruction": "put the green block in the bin"})
    u = env.unwrapped
    assert info["task"] == "block_in_bin" and u.instance.roles == {"block": "green_block"}
    assert obs["instruction"] == "put the green block in the bin" and env.action_space.shape == (7,)
    action = np.r_[u.station_output("ee_pose"), u.station_output("gripper_state")[0]]  # stay where it is
    times = [env.step(action)[4]["time_s"] for _ in range(3)]
    np.testing.assert_allclose(times, [0.1, 0.2, 0.3])  # one action per policy tick
    with pytest.raises(ValueError, match=r"shape \(1, 7\)"):
        env.step(np.zeros((10, 7)))
    # the next reset without a seed is episode 1 of seed 0, as in evaluation
    _, info = env.reset(options={"task": "open_drawer"})
    assert info["instance_seed"] == episode_seed(0, 1) and info["task"] == "open_drawer"


def test_bad_input_is_one_line(small_scenario, tmp_path, capsys):
    with pytest.raises(ValueError, match="unknown task 'nope'"):
        gymnasium.make(ENV_ID, task="nope", scenario=small_scenario)
    with pytest.raises(ValueError, match="action_mode"):
        gymnasium.make(ENV_ID, action_mode="joints", scenario=small_scenario)
    env = gymnasium.make(ENV_ID, scenario=small_scenario)
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(np.zeros((10, 7)))
    for options, message in (({"task": "nope"}, "unknown task 'nope'"), ({"colour": "red"}, "unknown reset options"),
                             ({"instruction": "dance"}, "none of the tasks' phrasings"),
                             ({"task": "open_drawer", "instruction": "close the drawer"}, "task 'close_drawer'"),
                             ({"episode": -1}, "episode")):
        with pytest.raises(ValueError, match=message):
            env.reset(seed=0, options=options)
    # a task's instance with a paraphrase of one's own: the task's roles, the text as given
    obs, info = env.reset(seed=0, options={"task": "pick_block", "instruction": "lift that thing"})
    assert obs["instruction"] == "lift that thing" and info["task"] == "pick_block"
    with pytest.raises(ValueError, match=r"shape \(10, 7\).*got \(7,\)"):
        env.step(np.zeros(7))
    with pytest.raises(TypeError, match="array of numbers"):
        env.step("forward")
    for reference, message in (("numpy", "MODULE:FUNCTION"), ("no_such_module_x:f", "cannot import"),
                               ("numpy:no_such_name", "has no"), ("numpy:pi", "not a callable"),
                               (f"{tmp_path}/missing.py:f", "does not exist")):
        with pytest.raises(ValueError, match=message):
            resolve_policy(reference)
    assert resolve_policy("numpy:zeros") is np.zeros
    with pytest.raises(ValueError, match="one of them"):
        EvalJob(None, tasks=["open_drawer"], episodes=1, seeds=[0])
    with pytest.raises(ValueError, match="learned policy"):  # a callable is given skill_override; the expert is not
        EvalJob("expert", tasks=["open_drawer"], episodes=1, seeds=[0], force_skill_at=1.0)
    assert EvalJob(None, tasks=["open_drawer"], episodes=1, seeds=[0], policy="numpy:zeros", force_skill_at=1.0).policy
    out = tmp_path / "eval"
    rc = main(["eval", "--policy", "no_such_module_x:f", "--tasks", "open_drawer", "--episodes", "1",
               "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "no_such_module_x" in err and not out.exists()
    with pytest.raises(SystemExit):  # argparse: --checkpoint and --policy exclude each other
        main(["eval", "--checkpoint", "expert", "--policy", "numpy:zeros", "--tasks", "open_drawer",
              "--episodes", "1", "--out", str(out)])
