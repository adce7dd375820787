"""Skill excursions: where the plan lets one go (constructed plans with known answers), and the
expert's executed excursions in closed loop against the skills' written definitions."""

import numpy as np
import pytest

from sdp_drake.skills import SKILLS
from sdp_drake.systems.excursions import INVERSE, allowed_skills, excursion_starts, with_excursions
from sdp_drake.systems.expert import Segment, gripper

NO_GRIPPER = [s for s in SKILLS if s not in ("open the gripper", "close the gripper")]


def _plan(*skills: str) -> list[Segment]:
    return [Segment(s, gripper(0.0)) for s in skills]


def test_no_excursion_at_an_object_or_holding_a_handle() -> None:
    open_, closed = [s for s in SKILLS if s != "open the gripper"], [s for s in SKILLS if s != "close the gripper"]
    pick = _plan("translate", "move down", "close the gripper", "move up", "translate")
    assert allowed_skills(pick) == [open_, open_, [], [], NO_GRIPPER, NO_GRIPPER]
    # a handle: closed on after a descent and pulled sideways, never lifted: nothing until released
    drawer = _plan("move down", "close the gripper", "translate", "open the gripper", "move up")
    assert allowed_skills(drawer) == [open_, [], [], [], [], open_]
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


def test_excursion_starts_are_each_segments_first_tick() -> None:
    assert excursion_starts({5: 1, 6: 1, 7: 2, 8: 2, 20: 3, 21: 3, 22: 4}) == [5, 7, 20, 22]


def test_expert_excursions_execute_their_skills_and_still_solve_the_task() -> None:
    from sdp_drake.systems.evaluate import PolicySpec, closed_loop
    from sdp_drake.systems.excursions import excursion_motions
    from sdp_drake.systems.rollout import run_episode
    from sdp_drake.systems.tasks import load_task, sample_instance

    loop = closed_loop(PolicySpec("expert"), expert=True, cameras=False)
    motions = []
    for task, seed in (("pick_block", 0), ("push_block", 0)):
        result = run_episode(loop, sample_instance(load_task(task), seed), excursions=3)
        assert result.success, f"{task} seed {seed} with excursions"
        motions += excursion_motions(result)
    # 3 excursions and their ways back per episode; the motion of the chunk that starts each one
    # is its skill by SKILL_DEFINITIONS, bar at most one (the arm still moving from before)
    assert len(motions) >= 10
    assert sum(m["steered"] for m in motions) >= len(motions) - 1, [m for m in motions if not m["steered"]]
