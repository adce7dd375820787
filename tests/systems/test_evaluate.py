"""The evaluator end to end, kept small: the scripted expert (cameras off where possible) and a
tiny randomly initialised policy for the paths that need a learned model."""

import importlib.util
import json
import re

from dataclasses import replace

import numpy as np
import pytest
import torch

from sdp_drake.systems.eval_job import EvalJob
from sdp_drake.browser import meshcat_payload
from sdp_drake.cli import main
from sdp_drake.skills import NUM_SKILLS, SKILLS
from sdp_drake.systems import evaluate as ev, policy_loop, scene
from sdp_drake.systems.expert_plans import PLANS, plan_skills
from sdp_drake.systems.scenario import load_scenario
from sdp_drake.systems.tasks import load_task

torch.set_num_threads(1)


def test_cli_expert_tables_timeline_html(tmp_path, capsys):
    out = tmp_path / "eval"
    rc = main(["eval", "--checkpoint", "expert", "--tasks", "pick_block", "--episodes", "1", "--seeds", "0", "1",
               "--workers", "2", "--out", str(out), "--timeline", "--html", "--skill-analysis", "--no-progress"])
    assert rc == 0
    res = json.loads((out / "results.json").read_text())
    task = res["tasks"]["pick_block"]
    per_seed = task["success_rate"]["per_seed"]
    assert set(per_seed) == {"0", "1"} and len(task["episodes"]) == 2
    for e in task["episodes"]:
        assert per_seed[str(e["seed"])] == float(e["success"])
    assert task["success_rate"]["mean"] == pytest.approx(np.mean(list(per_seed.values())))
    assert res["average"]["mean"] == pytest.approx(task["success_rate"]["mean"])
    assert task["success_rate"]["mean"] == 1.0  # the expert solves pick_block
    # The expert is its own ground truth (its agreement is 1 by construction; the agreement code is
    # tested on constructed labels below): every tick of both episodes is labelled, and the
    # matching pairs each skill of the task's plan with itself.
    sa = task["skill_analysis"]
    assert sa["ticks"] == sum(e["ticks"] for e in task["episodes"])
    assert sa["mapping"] == {s: s for s in plan_skills(load_task("pick_block").expert)}
    md = (out / "results.md").read_text()
    assert "| pick_block | 100.0 ± 0.0 | 2/2 = 100.0% [34.2, 100.0] | 100.0 | 100.0 |" in md and "Agreement" in md
    assert md in capsys.readouterr().out
    # Artefacts for the first episode of the first seed only.
    arts = task["episodes"][0]["artefacts"]
    assert sorted(p.name for p in (out / "episodes").iterdir()) == ["pick_block_s0_e0.html",
                                                                    "pick_block_s0_e0_timeline.png"]
    assert arts["timeline"].endswith("_timeline.png") and task["episodes"][1]["artefacts"] == {}
    payload = meshcat_payload(out / "episodes" / "pick_block_s0_e0.html")
    for name in (b"red_block", b"drawer_cabinet", b"animation"):
        assert name in payload


def _runs(labels) -> list[int]:
    """The labels with repeats collapsed: [4, 4, 1, 1, 4] -> [4, 1, 4]."""
    return [int(s) for i, s in enumerate(labels) if i == 0 or s != labels[i - 1]]


def test_expert_labels_follow_the_plan_tick_by_tick_and_end_with_the_expert():
    """Ground truth for a learned policy's n ticks: the expert's skill at each tick, in its plan's
    order; -1 for ticks after the expert's episode ended; a prefix for a shorter episode."""
    instance = scene.make_instance(load_task("pick_block"), 3, scene.scene_of(load_scenario()))
    spec = policy_loop.PolicySpec("expert", time_limit=5.0)  # the expert's episode: 50 ticks of 0.1 s
    labels = policy_loop.expert_labels(spec, instance, 56)
    assert labels.dtype == np.int64 and labels.shape == (56,)
    assert (labels[:50] >= 0).all() and (labels[50:] == -1).all(), labels
    plan = _runs([SKILLS.index(seg.skill) for seg in PLANS[instance.spec.expert](instance)])
    runs = _runs(labels[:50].tolist())
    assert len(runs) >= 3 and runs == plan[: len(runs)], (runs, plan)
    np.testing.assert_array_equal(policy_loop.expert_labels(spec, instance, 7), labels[:7])


# Constructed (router, expert) labels per seed, with the skill analysis they must give: an exact
# relabelling (the expert's labels ending early, the policy once with no skill); labels that are
# exactly independent (each pair once); a relabelling with one tick wrong.
_RELABEL = {4: 0, 1: 7, 2: 3, 6: 5}  # expert skill -> router skill
_CASES = {
    "relabelled": ({0: ([0, 0, 0, 7, 7, 3, 3, 5, 5, -1], [4, 4, 4, 1, 1, 2, 2, 6, 6, 6]),
                    1: ([0, 7, 7, 3, 3, 3], [4, 1, 1, -1, -1, -1])}, 1.0, 1.0, 12),
    "independent": ({0: ([0, 3], [4, 4]), 1: ([0, 3], [1, 1])}, 0.5, 0.0, 4),
    "one_wrong": ({0: ([0, 0, 0, 7, 7, 3, 3, 5, 5, 5], [4, 4, 4, 1, 1, 2, 2, 6, 6, 6]),
                   1: ([0, 0, 7, 3], [4, 4, 1, 1])}, 13 / 14, None, 14),
}


def _nmi_from_entropies(a, b) -> float:
    """NMI = 2 (H(a) + H(b) - H(a, b)) / (H(a) + H(b)), from label counts."""
    def entropy(labels) -> float:
        _, counts = np.unique(labels, axis=0, return_counts=True)
        p = counts / counts.sum()
        return float(-(p * np.log(p)).sum())

    ha, hb, hab = entropy(a), entropy(b), entropy(np.stack([a, b], 1))
    return 2 * (ha + hb - hab) / (ha + hb)


@pytest.mark.parametrize("case", sorted(_CASES))
def test_skill_analysis_of_constructed_labels(case, tmp_path, monkeypatch):
    """evaluate's skill analysis pools the episodes' ticks, drops the unlabelled ones, and gives
    the agreement after the best one-to-one matching and the NMI that each case was built with."""
    episodes, agreement, nmi, ticks = _CASES[case]

    def constructed(spec, task, seed, index, **kw):
        pred, gt = episodes[seed]
        return {"task": task, "seed": seed, "index": index, "success": False, "duration_s": 0.1 * len(pred),
                "wall_s": 0.0, "ticks": len(pred), "skills": pred, "gt_skills": gt, "artefacts": {}}

    monkeypatch.setattr(ev, "run_eval_episode", constructed)
    job = EvalJob("expert", tasks=["pick_block"], episodes=1, seeds=[0, 1], skill_analysis=True)
    sa = ev.evaluate(job, tmp_path, progress=False)["tasks"]["pick_block"]["skill_analysis"]
    assert sa["ticks"] == ticks and sa["agreement"] == pytest.approx(agreement)
    pred, gt = (np.concatenate([episodes[s][i] for s in (0, 1)]) for i in (0, 1))
    keep = (pred >= 0) & (gt >= 0)
    if nmi is None:  # no round number: a second formula, and scikit-learn where it is installed
        nmi = _nmi_from_entropies(pred[keep], gt[keep])
        if importlib.util.find_spec("sklearn") is not None:
            from sklearn.metrics import normalized_mutual_info_score

            assert normalized_mutual_info_score(gt[keep], pred[keep]) == pytest.approx(nmi)
    assert sa["nmi"] == pytest.approx(nmi, abs=1e-12)
    if agreement == 1.0:  # the matching undoes the relabelling
        assert sa["mapping"] == {SKILLS[r]: SKILLS[e] for e, r in _RELABEL.items()}


def test_chain_mode_expert(tmp_path):
    res = ev.evaluate(EvalJob("expert", tasks=[], episodes=0, seeds=[0], chains=1), tmp_path / "chains", progress=False)
    c = res["chains"]
    rates = [s["mean"] for s in c["in_a_row"]]
    assert len(rates) == 5 and all(a >= b for a, b in zip(rates, rates[1:]))
    (chain,) = c["rollouts"]
    planned = chain["planned"]
    assert len(planned) == 5 and all(a != b for a, b in zip(planned, planned[1:]))
    assert chain["completed"] == len(planned), chain  # the expert does every planned task without a reset
    assert c["average_length"]["mean"] == chain["completed"] == sum(rates)
    assert "Avg. Len." in (tmp_path / "chains" / "results.md").read_text()


def test_chain_sampling_respects_the_scene():
    rng = np.random.default_rng(1)
    for _ in range(50):
        steps = ev.sample_chain(rng, ["red_block", "green_block", "blue_block", "yellow_block"])
        drawer, gone = False, set()
        for a, b in zip(steps, steps[1:]):
            assert a.task != b.task
        for s in steps:
            assert not set(s.roles.values()) & gone
            if s.task in ("block_in_bin", "stack_blocks"):
                gone |= set(s.roles.values())
            assert s.task != ("close_drawer" if not drawer else "open_drawer")
            drawer = {"open_drawer": True, "close_drawer": False}.get(s.task, drawer)
    assert ev.chain_summary([0, 2, 5, 5]) == {"in_a_row": [0.75, 0.75, 0.5, 0.5, 0.5], "average_length": 3.0}
    with pytest.raises(ValueError, match="chain"):
        ev.sample_chain(rng, [], ["close_drawer"])


def test_generalization_instances():
    unseen = scene.scene_of(load_scenario(scene.GENERALIZATIONS["unseen"]))
    assert unseen.unseen == ("purple_block",) and "red_block" not in unseen.blocks
    for seed in range(10):
        inst = scene.make_instance(load_task("stack_blocks"), seed, unseen)
        assert inst.roles["block"] == "purple_block" and "purple" in inst.instruction
        assert len(set(inst.roles.values())) == 2
    shape = scene.scene_of(load_scenario(scene.GENERALIZATIONS["unseen_shape"]))
    assert shape.unseen == ("orange_cylinder",) and "red_block" not in shape.blocks
    for task in ("pick_block", "push_block", "stack_blocks", "open_drawer"):
        for seed in range(5):
            inst = scene.make_instance(load_task(task), seed, shape)
            # resting on the table: half the cylinder's 5 cm length, not a 4.5 cm block's half side
            assert inst.block_poses["orange_cylinder"].translation()[2] == pytest.approx(0.025, abs=2e-4)
            if "block" in inst.roles:  # named by its colour and its shape
                assert inst.roles["block"] == "orange_cylinder" and "orange cylinder" in inst.instruction
                assert "red" not in inst.instruction and "orange block" not in inst.instruction
    distract = scene.scene_of(load_scenario(scene.GENERALIZATIONS["distractors"]))
    assert distract.distractors == ("purple_block", "orange_cylinder") and not distract.unseen
    for seed in range(10):
        inst = scene.make_instance(load_task("push_block"), seed, distract)
        assert set(distract.distractors) <= set(inst.block_poses) and set(inst.roles.values()) <= set(distract.blocks)
        for d in distract.distractors:
            p = inst.block_poses[d].translation()[:2]
            assert min(np.linalg.norm(p - inst.block_poses[b].translation()[:2]) for b in distract.blocks) >= 0.09


def _footprint_radius(name: str) -> float:
    """The widest a model reaches from its centre in the table's plane, read off its SDF."""
    from sdp_drake.models import MODELS_DIR

    text = (MODELS_DIR / "objects" / f"{name}.sdf").read_text()
    if box := re.search(r"<box><size>([\d.]+) ([\d.]+) [\d.]+</size>", text):
        return float(np.hypot(float(box[1]), float(box[2]))) / 2
    return float(re.search(r"<radius>([\d.]+)</radius>", text)[1])


def test_distractors_are_placed_wholly_on_the_table():
    """Every distractor of the evaluation's scene (protocol seeds) and of randomised training
    scenes (three each) rests with its whole footprint inside the table, whose extent comes from
    its SDF: a 1.2 m square welded centred on the world origin, and clear of the bin and the
    cabinet (their SDFs' boxes). (Placements reached x = 0.66 and a third of the evaluation's
    fell off the edge.)"""
    from sdp_drake.data_recipe import SceneRandomization
    from sdp_drake.models import MODELS_DIR
    from sdp_drake.systems.scene import DISTRACTOR_SHAPES, episode_seed, randomize_scene
    from sdp_drake.systems.tasks import load_task_file

    size = re.search(r"<box><size>([\d.]+) ([\d.]+)", (MODELS_DIR / "scene" / "table.sdf").read_text())
    half_x, half_y = float(size[1]) / 2, float(size[2]) / 2
    placed = []
    distract = scene.scene_of(load_scenario(scene.GENERALIZATIONS["distractors"]))
    for task in ("pick_block", "block_in_bin", "push_block", "rotate_block"):
        for seed in (100, 101, 102):
            for i in range(7):
                inst = scene.make_instance(load_task(task), episode_seed(seed, i), distract)
                placed += [(d, inst.block_poses[d].translation()) for d in distract.distractors]
    base, blocks = load_scenario(), list(load_task_file().blocks)
    for i in range(40):
        seed = episode_seed(22, i)  # configs/data/random.yaml's start scenes: three distractors
        drawn = randomize_scene(base, blocks, "stack_blocks", [], SceneRandomization(distractors=3), seed)
        inst = scene.make_instance(load_task("stack_blocks"), seed, scene.scene_of(drawn.scenario))
        poses = scene.place_distractors(inst, drawn.distractors, seed, rest_z=dict(DISTRACTOR_SHAPES))
        placed += list((d, X.translation()) for d, X in poses.items())
    assert len(placed) == 168 + 120
    furniture = [_fixed_footprint(o) for o in load_scenario().objects if o.name in ("bin", "drawer_cabinet")]
    for name, p in placed:
        r = _footprint_radius(name)
        assert abs(p[0]) + r <= half_x and abs(p[1]) + r <= half_y, (name, p)
        for x0, x1, y0, y1 in furniture:  # clear of the bin and of the cabinet with its drawer pulled out
            assert p[0] + r <= x0 or p[0] - r >= x1 or p[1] + r <= y0 or p[1] - r >= y1, (name, p)


def _fixed_footprint(obj) -> tuple[float, float, float, float]:
    """The table-plane rectangle a fixed model's collision boxes cover (link poses included, a
    prismatic joint's travel along -x added), from its SDF: (x0, x1, y0, y1) in the world."""
    from sdp_drake.systems.scenario import resolve_model_url

    text = resolve_model_url(obj.file).read_text()
    xs, ys = [], []
    for link in re.findall(r"<link name=.*?</link>", text, flags=re.S):
        offset = re.match(r'<link name="[^"]*"><pose>([-\d.]+) ([-\d.]+)', link)
        ox, oy = (float(offset[1]), float(offset[2])) if offset else (0.0, 0.0)
        for px, py, sx, sy in re.findall(
                r"<collision name=\"[^\"]*\"><pose>([-\d.]+) ([-\d.]+) [^<]*</pose><geometry><box><size>([\d.]+) ([\d.]+)",
                link):
            xs += [obj.pose.xyz[0] + ox + float(px) - float(sx) / 2, obj.pose.xyz[0] + ox + float(px) + float(sx) / 2]
            ys += [obj.pose.xyz[1] + oy + float(py) - float(sy) / 2, obj.pose.xyz[1] + oy + float(py) + float(sy) / 2]
    travel = max((float(u) for u in re.findall(r"<upper>([\d.]+)</upper>", text)), default=0.0)
    return min(xs) - travel, max(xs), min(ys), max(ys)


@pytest.mark.parametrize("generalization, block", [("unseen", "purple_block"), ("unseen_shape", "orange_cylinder")])
def test_expert_picks_the_unseen_object(generalization, block):
    spec = policy_loop.PolicySpec("expert", scene.GENERALIZATIONS[generalization])
    rec = ev.run_eval_episode(spec, "pick_block", 0, 0)
    assert rec["roles"]["block"] == block and rec["success"], rec


def test_learned_policy_forced_skill_video_and_gt(tiny_checkpoint, tmp_path):
    job = EvalJob(tiny_checkpoint, tasks=["pick_block"], episodes=1, seeds=[3], time_limit=1.5, timeline=True,
                  video="avi", skill_analysis=True, force_skill_at=0.5)
    res = ev.evaluate(job, tmp_path / "tiny", progress=False)
    assert res["config"]["policy"] == "sdp" and not res["errors"]
    assert res["config"]["execute_steps"] == 10  # the default scenario executes whole chunks
    assert res["config"]["denoise_steps"] is None  # the checkpoint's own
    # --denoise-steps reaches the policy of the workers' loops (and keys them: the default one is another)
    assert policy_loop.closed_loop(policy_loop.PolicySpec(str(tiny_checkpoint), denoise_steps=2)).policy.denoise_steps == 2
    assert policy_loop.closed_loop(policy_loop.PolicySpec(str(tiny_checkpoint))).policy.denoise_steps is None
    assert policy_loop.closed_loop(policy_loop.PolicySpec(str(tiny_checkpoint), sigma_range=(0.1, 1.0))).policy.sigma_range == (0.1, 1.0)
    assert res["config"]["sigma_range"] is None
    (episode,) = res["tasks"]["pick_block"]["episodes"]
    assert episode["ticks"] == 15 and not episode["success"]
    import cv2

    cap = cv2.VideoCapture(episode["artefacts"]["video"])
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 15
    cap.release()
    # the expert labels all 15 ticks (it runs as long as the policy did); agreement counts whole ticks
    sa = res["tasks"]["pick_block"]["skill_analysis"]
    assert res["skill_analysis"] == sa  # one task: pooled over all tasks is that task's
    assert sa["ticks"] == 15 and (15 * sa["agreement"]) == pytest.approx(round(15 * sa["agreement"]))
    (forced,) = res["forced_skill"]
    branches = forced["branches"]
    assert [b["forced"] for b in branches] == list(range(NUM_SKILLS))
    # The override reaches the router: the policy reports the forced skill...
    assert [b["reported"] for b in branches] == list(range(NUM_SKILLS))
    assert [b["forced_name"] for b in branches] == list(SKILLS)
    # ...from the same state and sampler seed, and the skill changes the commanded motion.
    assert len({b["emitted_at_s"] for b in branches}) == 1
    commanded = np.array([b["commanded_dp"] for b in branches])
    assert np.ptp(commanded, axis=0).max() > 5e-5  # a random model: small, but not identical
    assert "Forced skills" in (tmp_path / "tiny" / "results.md").read_text()


def test_bad_input_is_one_line(tmp_path, capsys):
    full = tmp_path / "full"
    full.mkdir()
    (full / "x").write_text("")
    cases = [
        (["--checkpoint", "expert", "--tasks", "juggle"], "unknown task 'juggle'"),
        (["--checkpoint", str(tmp_path / "nope.safetensors"), "--tasks", "pick_block"], "does not exist"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--out", str(full)], "not an empty directory"),
        (["--checkpoint", "expert", "--chains", "1", "--chain-tasks", "pick_block"], "cannot be chained"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--force-skill-at", "1"], "--force-skill-at needs a"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--steer", "2"], "--steer needs a learned policy"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--skill-plan", "yaw:1"], "--skill-plan needs a"),
        (["--checkpoint", "sdp_default", "--tasks", "pick_block", "--skill-plan", "jump:1"], "unknown skill 'jump'"),
        (["--checkpoint", "sdp_default", "--tasks", "pick_block", "--steer", "-1"], "steer must be >= 0"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--execute-steps", "11"], "execute_steps must be in"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--denoise-steps", "0"], "denoise_steps must be >= 1"),
        (["--checkpoint", "expert", "--tasks", "pick_block", "--sigma-range", "2.5", "0.05"], "0 < sigma_min < sigma_max"),
    ]
    for extra, message in cases:
        argv = ["eval", "--episodes", "1", "--no-progress"] + extra
        if "--out" not in extra:
            argv += ["--out", str(tmp_path / "o")]
        assert main(argv) == 2, extra
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "o").exists()


def test_steer_scores_every_skill_at_moments_of_the_whole_episode(tiny_checkpoint, tmp_path):
    from sdp_drake.skill_motion import Motion, steered

    job = EvalJob(tiny_checkpoint, tasks=["pick_block"], episodes=1, seeds=[3], time_limit=3.0, steer=2)
    res = ev.evaluate(job, tmp_path / "steer", progress=False)
    (episode,) = res["steer"]["episodes"]
    assert len(episode["times"]) == 2 and all(0 < t <= episode["free_duration_s"] - 1.0 + 1e-9 for t in episode["times"])
    branches = episode["branches"]
    assert len(branches) == 2 * NUM_SKILLS
    assert [b["reported"] for b in branches] == 2 * list(range(NUM_SKILLS))  # the override reaches the router
    for b in branches:  # the verdict is the written definition applied to the recorded motion
        assert b["steered"] == steered(b["forced_name"], Motion.from_record(b))
        assert b["opening_after_m"] - b["opening_before_m"] == pytest.approx(b["gripper_change_m"], abs=2e-5)
    per = res["steer"]["per_skill"]
    assert sum(r["branches"] for r in per.values()) == 2 * NUM_SKILLS
    assert res["steer"]["moments"] == 2 and sum(res["steer"]["router_share"].values()) == pytest.approx(1.0)
    assert "Steering" in (tmp_path / "steer" / "results.md").read_text() and (tmp_path / "steer" / "steer.png").is_file()


def test_a_fork_leaves_the_free_rollout_as_it_would_have_gone(tiny_checkpoint):
    """The free rollout that steer forks goes on after a fork as if nothing had been forked: at the
    next moment its plant state and its sampler's state are the unforked rollout's (each branch
    starts from the episode's sampler seed, so the branches must not hand theirs on)."""
    from sdp_drake.systems.rollout import run_episode
    from sdp_drake.systems.steer import steer_experiment

    loop = policy_loop.closed_loop(policy_loop.PolicySpec(str(tiny_checkpoint)))
    plant = loop.station.plant

    def now() -> tuple[np.ndarray, torch.Tensor]:
        return (plant.GetPositions(plant.GetMyContextFromRoot(loop.simulator.get_context())).copy(),
                loop.policy.sampler_state().clone())

    instance = policy_loop.episode_instance(loop, "pick_block", 3, 0)
    steer_experiment(loop, instance, [3.0, 5.0], skills=[3], seed=instance.seed)
    forked = now()  # steer_experiment leaves the free rollout at its last moment
    instance = policy_loop.episode_instance(loop, "pick_block", 3, 0)
    run_episode(loop, instance, record=False, time_limit=5.0, stop_on_success=False)
    free = now()
    np.testing.assert_array_equal(forked[0], free[0])
    assert torch.equal(forked[1], free[1])


def test_held_out_phrasings_keep_the_protocol_instances():
    """--generalization phrasing: the same roles and layout as the protocol's episode, the words
    from the held-out bank."""
    import yaml

    from sdp_drake.systems.scene import episode_seed

    scenario = load_scenario()
    bank = yaml.safe_load(open(ev.HELD_OUT_PHRASINGS["phrasing"]))
    for task in ("stack_blocks", "push_block", "open_drawer"):
        seed = episode_seed(100, 2)
        plain = scene.make_instance(load_task(task), seed, scene.scene_of(scenario))
        worded = scene.make_instance(load_task(task), seed, scene.scene_of(scenario, ev.HELD_OUT_PHRASINGS["phrasing"]))
        assert worded.roles == plain.roles and worded.choices == plain.choices
        assert all(np.allclose(worded.block_poses[b].GetAsMatrix4(), plain.block_poses[b].GetAsMatrix4())
                   for b in plain.block_poses)
        patterns = [re.escape(t).replace(r"\{block\}", r"\w+").replace(r"\{base\}", r"\w+")
                    .replace(r"\{side\}", r"\w+") for t in bank[task]]
        assert any(re.fullmatch(p, worded.instruction) for p in patterns), worded.instruction


def test_moved_camera_scene_is_moved_and_turned_as_documented():
    base, moved = load_scenario(), load_scenario(scene.GENERALIZATIONS["camera"])
    a, b = ([c for c in s.cameras if c.name == "static"][0].pose for s in (base, moved))
    va, vb = np.subtract(a.look_at, a.xyz), np.subtract(b.look_at, b.xyz)
    turn = np.degrees(np.arccos(va @ vb / np.linalg.norm(va) / np.linalg.norm(vb)))
    assert np.linalg.norm(np.subtract(b.xyz, a.xyz)) == pytest.approx(0.041, abs=1e-3) and turn == pytest.approx(5.0, abs=0.1)
    assert [o.name for o in moved.objects] == [o.name for o in base.objects]


def test_an_interrupted_evaluation_resumes_to_the_same_results(tmp_path, monkeypatch):
    """Killed after two of its four jobs (KeyboardInterrupt, as Ctrl-C or a session's end), an
    evaluation keeps those two in OUT/.jobs/, and --resume runs only the other two, to the results
    of the same evaluation never interrupted."""
    run = ev.run_unordered
    ran: list[int] = []

    def counting(fn, jobs, workers, **kw):
        ran.extend(j[0] for j in jobs)
        return run(fn, jobs, workers, **kw)

    def dying(fn, jobs, workers, **kw):
        for n, result in enumerate(run(fn, jobs, workers, **kw)):
            if n == 2:
                raise KeyboardInterrupt
            yield result

    job = EvalJob("expert", tasks=["pick_block"], episodes=2, seeds=[4, 5], time_limit=1.0)
    kw = {"progress": False}
    whole = ev.evaluate(job, tmp_path / "whole", **kw)
    out = tmp_path / "cut"
    monkeypatch.setattr(ev, "run_unordered", dying)
    with pytest.raises(KeyboardInterrupt):
        ev.evaluate(job, out, **kw)
    assert len(list((out / ".jobs").glob("job_*.pkl"))) == 2 and not (out / "results.json").exists()
    monkeypatch.setattr(ev, "run_unordered", counting)
    with pytest.raises(FileExistsError, match="--resume"):
        ev.evaluate(job, out, **kw)
    with pytest.raises(ValueError, match="other options"):
        ev.evaluate(replace(job, time_limit=2.0), out, progress=False, resume=True)
    assert ran == []
    resumed = ev.evaluate(job, out, **kw, resume=True)
    assert len(ran) == 2 and resumed["timing"]["resumed_jobs"] == 2
    assert not (out / ".jobs").exists()
    def outcomes(res):  # all but each episode's wall time
        return res["average"], res["errors"], [{k: v for k, v in e.items() if k != "wall_s"}
                                               for e in res["tasks"]["pick_block"]["episodes"]]

    assert outcomes(resumed) == outcomes(whole)
    with pytest.raises(FileExistsError, match="nothing to resume"):
        ev.evaluate(job, out, **kw, resume=True)


def test_a_job_file_makes_the_job_its_flags_make(tmp_path, capsys):
    from sdp_drake.cli import build_parser

    def job_of(argv: list[str]) -> EvalJob:
        argv = ["eval", *argv, "--out", str(tmp_path / "o")]
        return EvalJob.from_args(build_parser(argv).parse_args(argv))

    flags = job_of(["--checkpoint", "expert", "--tasks", "pick_block", "--episodes", "2", "--seeds", "3", "4",
                    "--time-limit", "5"])
    path = tmp_path / "job.yaml"
    path.write_text("checkpoint: expert\ntasks: [pick_block]\nepisodes: 2\nseeds: [3, 4]\ntime_limit: 5\n")
    assert EvalJob.from_file(path) == flags == job_of(["--job", str(path)])
    assert flags != job_of(["--checkpoint", "expert", "--tasks", "pick_block", "--episodes", "2", "--seeds", "3"])
    with pytest.raises(ValueError, match="drop --episodes"):
        job_of(["--job", str(path), "--episodes", "3"])
    path.write_text("checkpoint: expert\ntasks: [pick_block]\nepisodez: 2\n")
    assert main(["eval", "--job", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "did you mean 'episodes'" in err, err
    assert not (tmp_path / "o").exists()
