"""Skill excursions: where the plan lets one go (constructed plans with known answers), and the
expert's executed excursions in closed loop against the skills' written definitions."""

import numpy as np
import pytest

from sdp_drake.data_recipe import CollectJob
from sdp_drake.skills import SKILLS
from sdp_drake.systems.excursions import (INVERSE, added_seconds, allowed_skills, excursion, excursion_starts,
                                          with_excursions)
from sdp_drake.systems.expert import ExpertOptions
from sdp_drake.systems.expert_plans import Segment, gripper

NO_GRIPPER = [s for s in SKILLS if s not in ("open the gripper", "close the gripper")]


def _plan(*skills: str) -> list[Segment]:
    return [Segment(s, gripper(0.0)) for s in skills]


def test_at_an_object_a_lift_or_the_gripper_and_at_a_handle_only_releasing_it() -> None:
    open_, closed = [s for s in SKILLS if s != "open the gripper"], [s for s in SKILLS if s != "close the gripper"]
    at_object, release = ["move up", "close the gripper"], ["open the gripper"]
    pick = _plan("translate", "move down", "close the gripper", "move up", "translate")
    assert allowed_skills(pick) == [open_, open_, at_object, release, NO_GRIPPER, NO_GRIPPER]
    # a handle: closed on after a descent and pulled sideways, never lifted: only let go of it
    drawer = _plan("move down", "close the gripper", "translate", "open the gripper", "move up")
    assert allowed_skills(drawer) == [open_, at_object, release, release, at_object, open_]
    # placing a carried block: at the bin only a lift (opening is the plan's, it would drop the block)
    place = _plan("move down", "close the gripper", "move up", "move down", "open the gripper")
    assert allowed_skills(place)[3:5] == [NO_GRIPPER, ["move up"]]
    # closing in free space (push_block's first move) holds nothing; then only opening changes the gripper
    assert allowed_skills(_plan("close the gripper", "translate")) == [open_, closed, closed]


def test_with_excursions_inserts_pairs_at_allowed_gaps_and_keeps_the_plan() -> None:
    plan = _plan("translate", "yaw", "open the gripper", "move down", "close the gripper", "move up")
    allowed = allowed_skills(plan)
    for seed in range(20):
        out = with_excursions(plan, 3, np.random.default_rng(seed))
        assert [s for s in out if not s.excursion] == plan
        inserted = [i for i, s in enumerate(out) if s.excursion]
        assert [out[i].excursion for i in inserted] == [1, 2, 3, 4, 5, 6]
        for a, b in zip(inserted[::2], inserted[1::2]):
            assert b == a + 1 and out[b].skill == INVERSE[out[a].skill]
            gap = sum(not s.excursion for s in out[:a])  # plan segments before it
            assert out[a].skill in allowed[gap]
    assert with_excursions(plan, 0, np.random.default_rng(0)) == plan
    with pytest.raises(ValueError):
        with_excursions(plan, -1, np.random.default_rng(0))


def test_a_descent_without_room_is_left_out_with_its_way_back() -> None:
    from sdp_drake.systems.excursions import DESCENT_M, MIN_CLEARANCE_M
    from sdp_drake.systems.expert_plans import Waypoint
    from sdp_drake.skill_motion import MIN_MOVE

    for z, room in ((MIN_CLEARANCE_M + 0.01, False), (MIN_CLEARANCE_M + DESCENT_M[1], True)):
        go, back = excursion("move down", np.random.default_rng(0))
        start = Waypoint(np.array([0.4, 0.0, z]), np.eye(3), 0.07)
        goal = go.target(None, start)
        if room:  # as far as its definition asks, and no lower than the clearance
            assert MIN_MOVE <= start.p[2] - goal.p[2] and goal.p[2] >= MIN_CLEARANCE_M - 1e-12
            assert back.target(None, goal) is start
        else:  # e.g. rotate_block's 3 cm lift: a shorter descent would not be "move down"
            assert goal is None and back.target(None, start) is None


def test_a_turn_keeps_the_approach_axis_even_when_the_fingers_lean() -> None:
    from scipy.spatial.transform import Rotation

    from sdp_drake.actions import R_DOWN
    from sdp_drake.systems.expert_plans import Waypoint
    from sdp_drake.skill_motion import MAX_TURN_DRIFT, MIN_TURN, turn_angles

    for lean in (0.0, 20.0):  # pointing down; push_block's spatula roll
        R = Rotation.from_euler("x", lean, degrees=True).as_matrix() @ R_DOWN
        for skill in ("yaw", "rotate"):
            for seed in range(5):
                go, _ = excursion(skill, np.random.default_rng(seed))
                goal = go.target(None, Waypoint(np.array([0.4, 0.0, 0.2]), R, 0.0))
                yaw, tilt = turn_angles(R, goal.R)
                assert tilt < 1e-3 < MAX_TURN_DRIFT and abs(yaw) >= MIN_TURN, (lean, skill, yaw, tilt)  # acos: ~1e-6 deg


def test_a_longer_excursion_goes_as_much_further_at_the_same_speed() -> None:
    from sdp_drake.systems.expert_plans import Waypoint

    start = Waypoint(np.array([0.4, 0.0, 0.3]), np.eye(3), 0.0)
    for skill in ("move up", "move down", "translate"):
        (go1, _), (go2, back2) = (excursion(skill, np.random.default_rng(7), seconds=s) for s in (1.0, 2.0))
        d1, d2 = (np.linalg.norm(g.target(None, start).p - start.p) for g in (go1, go2))
        assert d2 == pytest.approx(2.0 * d1) and go2.min_seconds == back2.min_seconds == 2.0, skill
    # the fingers keep their speed and hold: a 1 s opening, then 1 s more of the same skill
    assert [(s.skill, s.min_seconds) for s in excursion("open the gripper", np.random.default_rng(0), seconds=2.0)] == [
        ("open the gripper", 1.0), ("open the gripper", 1.0), ("close the gripper", 1.0), ("close the gripper", 1.0)]
    assert added_seconds(3, 2.0) == 6.0 and added_seconds(3, 1.0) == 0.0  # three pairs, one more second each way
    with pytest.raises(ValueError, match="one chunk"):
        excursion("yaw", np.random.default_rng(0), seconds=0.5)
    with pytest.raises(ValueError, match="excursion_seconds"):
        ExpertOptions(excursions=1, excursion_seconds=0.9)
    with pytest.raises(ValueError, match="needs excursions"):
        CollectJob("", "pick_block", 1, excursion_seconds=2.0)


def test_in_a_two_second_excursion_every_chunk_of_its_first_second_is_the_skill(tmp_path) -> None:
    """A chunk that starts k ticks into a 1 s excursion runs k ticks into its way back; in a 2 s
    one, every chunk that starts in its first second is the skill alone, by its written
    definition (sdp_drake.skill_motion), and so most of its ticks' chunks are. The fingers move
    at their own speed and then hold."""
    from sdp_drake.skill_motion import chunks_are_skills
    from sdp_drake.state_files import read_state_demos
    from sdp_drake.systems.collect import collect_demos

    share = {}
    for seconds in (1.0, 2.0):
        out = tmp_path / f"pick_{seconds}.hdf5"
        job = CollectJob("", "pick_block", 1, seed=3, excursions=3, excursion_seconds=seconds)
        assert collect_demos(job, out, progress=False, images=False).successes == 1
        demo = next(read_state_demos(out)).arrays
        forced = demo["forced_skills"]
        is_skill = chunks_are_skills(demo["actions"], forced, 10)
        marked = forced >= 0
        assert 30 * seconds <= marked.sum() <= 90 * seconds  # three excursions and their ways back
        share[seconds] = is_skill[marked].mean()
        onsets = np.flatnonzero(marked & (forced != np.concatenate([[-1], forced[:-1]])))
        if seconds == 2.0:  # bar the tenth of a gripper's, when its 1 s ramp has under 1 cm to go
            assert len(onsets) >= 4 and all(is_skill[t:t + 10].sum() >= 9 for t in onsets), onsets
    assert share[2.0] >= share[1.0] + 0.1, share


def test_excursion_starts_are_each_segments_first_tick() -> None:
    assert excursion_starts({5: 1, 6: 1, 7: 2, 8: 2, 20: 3, 21: 3, 22: 4}) == [5, 7, 20, 22]


def test_expert_excursions_execute_their_skills_and_still_solve_the_task() -> None:
    from sdp_drake.systems.excursions import excursion_motions
    from sdp_drake.systems.policy_loop import PolicySpec, closed_loop
    from sdp_drake.systems.rollout import run_episode
    from sdp_drake.systems.tasks import load_task, sample_instance

    loop = closed_loop(PolicySpec("expert"), expert=True, cameras=False)
    motions = []
    for task, seed in (("pick_block", 0), ("push_block", 0)):
        result = run_episode(loop, sample_instance(load_task(task), seed), expert=ExpertOptions(excursions=3))
        assert result.success, f"{task} seed {seed} with excursions"
        motions += excursion_motions(result)
    # 3 excursions and their ways back per episode; the motion of the chunk that starts each one
    # is its skill by SKILL_DEFINITIONS, bar at most one (the arm still moving from before)
    assert len(motions) >= 10
    assert sum(m["steered"] for m in motions) >= len(motions) - 1, [m for m in motions if not m["steered"]]


def test_excursions_are_collected_marked_and_condition_the_denoiser(tmp_path) -> None:
    """Collected with excursions, a file marks their ticks with their skill (forced_skills); a
    training batch conditions the denoiser on that skill and keeps it out of the router's labels."""
    import torch

    from sdp_drake.demos import read_episode
    from sdp_drake.policy.config import make_config
    from sdp_drake.policy.data import DemoDataset, load_episodes
    from sdp_drake.policy.train import initial_model
    from sdp_drake.systems.collect import collect_demos

    out = tmp_path / "pick.hdf5"
    summary = collect_demos(CollectJob("", "pick_block", 1, seed=3, excursions=2), out, progress=False)
    assert summary.successes == 1
    demo = read_episode(out, 0, images=False)
    forced, skills = demo["forced_skills"], demo["skills"]
    marked = forced >= 0
    assert 20 <= marked.sum() <= 60  # two excursions and their ways back, each at least a chunk of 10 ticks
    assert np.array_equal(forced[marked], skills[marked])

    cfg = make_config("tiny", "sdp")
    ds = DemoDataset(load_episodes([out], cfg), cfg)
    on_plan = [forced[t] < 0 for _, t in ds.index]
    index = np.flatnonzero(np.logical_not(on_plan))[:4].tolist() + [int(np.argmax(on_plan))]
    batch = ds.batch(index)
    assert batch["forced_skill"].tolist() == [int(forced[ds.index[i][1]]) for i in index]
    assert (batch["skills"][:4] == -1).all() and batch["skills"][4] == skills[ds.index[index[4]][1]] >= 0
    model = initial_model(cfg, ds._proprio[0].shape[1])
    losses = model(batch, torch.full((5,), 0.5), torch.randn_like(batch["actions"]))
    assert losses["skill_index"][:4].tolist() == batch["forced_skill"][:4].tolist()


@pytest.mark.parametrize("flags, message", [
    (["--excursions", "-1"], "--excursions must be an integer >= 0"),
    (["--excursions", "2", "--from-skill", "move up", "--max-seconds", "2"], "--excursions cannot be combined with --from-skill"),
    (["--excursions", "2", "--excursion-seconds", "0.5"], "--excursion-seconds must be a number >= 1"),
    (["--excursion-seconds", "2"], "--excursion-seconds needs excursions > 0"),
])
def test_collect_refuses_bad_excursions_in_one_line(tmp_path, capsys, flags, message) -> None:
    from sdp_drake.cli import main

    out = tmp_path / "x.hdf5"
    assert main(["collect", "--task", "pick_block", "--episodes", "1", "--out", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and not out.exists()
