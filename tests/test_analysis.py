"""Pure analysis helpers against closed-form answers (no Drake)."""

import math

import cv2
import numpy as np
import pytest

from sdp_drake.analysis import (
    SKILL_COLOURS,
    confusion_matrix,
    cosine_similarity_matrix,
    format_mean_std,
    markdown_table,
    mean_std,
    normalized_mutual_information,
    plot_router_scores,
    plot_similarity_matrices,
    plot_skill_timeline,
    plot_tcp_traces,
    skill_agreement,
    write_video,
)
from sdp_drake.skills import SKILLS


def test_nmi_identical_and_relabelled_is_one():
    a = np.array([0, 0, 1, 1, 2, 2, 3, 3, 3])
    assert normalized_mutual_information(a, a) == pytest.approx(1.0)
    perm = np.array([5, 2, 7, 0])[a]
    assert normalized_mutual_information(a, perm) == pytest.approx(1.0)


def test_nmi_independent_is_zero():
    # Every pair (i, j) occurs equally often: the labelings are exactly independent.
    a, b = np.meshgrid(np.arange(4), np.arange(3), indexing="ij")
    assert normalized_mutual_information(a.ravel(), b.ravel()) == pytest.approx(0.0, abs=1e-12)
    rng = np.random.default_rng(0)
    x, y = rng.integers(0, 8, 20000), rng.integers(0, 8, 20000)
    assert normalized_mutual_information(x, y) < 0.01


def test_nmi_closed_form():
    # a = [0,0,1,1], b = [0,0,0,1]: H(a) = ln 2, H(b) = -(3/4 ln 3/4 + 1/4 ln 1/4),
    # I = H(b) - H(b|a) = H(b) - 1/2 ln 2.
    a, b = [0, 0, 1, 1], [0, 0, 0, 1]
    hb = -(0.75 * math.log(0.75) + 0.25 * math.log(0.25))
    expected = (hb - 0.5 * math.log(2)) / ((math.log(2) + hb) / 2)
    assert normalized_mutual_information(a, b) == pytest.approx(expected)
    assert normalized_mutual_information(a, b) == pytest.approx(normalized_mutual_information(b, a))


def test_nmi_skips_unknown_and_constant():
    assert normalized_mutual_information([1, 1, -1], [2, 2, 5]) == 1.0
    assert math.isnan(normalized_mutual_information([-1], [3]))
    with pytest.raises(ValueError, match="length"):
        normalized_mutual_information([1, 2], [1])


def test_agreement_after_matching():
    gt = np.array([0, 0, 1, 1, 2, 2, 2, 5])
    perm = {0: 4, 1: 6, 2: 3, 5: 0}
    pred = np.array([perm[g] for g in gt])
    acc, mapping = skill_agreement(pred, gt)
    assert acc == 1.0
    assert mapping == {v: k for k, v in perm.items()}
    # One tick wrong out of 8, the rest permuted.
    pred[0] = 6
    acc, _ = skill_agreement(pred, gt)
    assert acc == pytest.approx(7 / 8)
    # Many-to-one predictions cannot all be matched: two clusters map to one skill at most once.
    acc, mapping = skill_agreement([0, 0, 1, 1], [3, 3, 3, 3])
    assert acc == 0.5 and len(set(mapping.values())) == len(mapping)
    assert math.isnan(skill_agreement([-1], [-1])[0])


def test_confusion_matrix_counts():
    C = confusion_matrix([0, 1, 1, -1], [0, 1, 2, 2])
    assert C.shape == (8, 8) and C.sum() == 3 and C[1, 2] == 1 and C[0, 0] == 1


def test_mean_std_and_tables():
    assert mean_std([0.5, 1.0]) == (0.75, pytest.approx(math.sqrt(0.125)))
    assert mean_std([0.4]) == (0.4, 0.0)
    assert format_mean_std([0.5, 1.0]) == "75.0 ± 35.4"
    assert format_mean_std([0.25]) == "25.0"
    assert format_mean_std([3.0, 3.0], percent=False, digits=2) == "3.00 ± 0.00"
    md = markdown_table(["task", "success"], [["pick", "75.0 ± 35.4"]])
    assert md.splitlines() == ["| task | success |", "| --- | ---: |", "| pick | 75.0 ± 35.4 |"]
    with pytest.raises(ValueError):
        markdown_table(["a", "b"], [["x"]])


def test_timeline_png(tmp_path):
    t = np.arange(30) * 0.1
    skills = np.repeat([4, 1, 2, 6, 5, 3], 5)
    gt = skills.copy()
    gt[-3:] = -1
    fig = plot_skill_timeline(t, skills, gt, path=tmp_path / "tl.png", title="pick")
    img = cv2.imread(str(tmp_path / "tl.png"))
    assert img is not None and img.shape[0] > 100 and img.shape[1] > 300
    assert len(fig.axes) == 2
    labels = [tick.get_text() for tick in fig.axes[0].get_yticklabels()]
    assert labels == list(SKILLS)
    with pytest.raises(ValueError):
        plot_skill_timeline(t, skills[:-1])


def test_cosine_similarity_closed_form():
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(8, 8)))
    assert cosine_similarity_matrix(q * rng.uniform(0.1, 5, (8, 1))) == pytest.approx(np.eye(8), abs=1e-12)
    x = np.array([[1.0, 0.0], [1.0, 1.0], [-2.0, 0.0]])
    expected = np.array([[1, 1 / math.sqrt(2), -1], [1 / math.sqrt(2), 1, -1 / math.sqrt(2)],
                         [-1, -1 / math.sqrt(2), 1]])
    assert cosine_similarity_matrix(x) == pytest.approx(expected)


def test_router_scores_plot_colours_follow_the_skills(tmp_path):
    t = np.arange(20) * 0.1
    scores = np.zeros((20, 8))
    scores[:10, 2] = 1.0  # all mass on "open the gripper" (green), then on "move up" (red)
    scores[10:, 3] = 1.0
    plot_router_scores(t, scores, path=tmp_path / "scores.png")
    img = cv2.cvtColor(cv2.imread(str(tmp_path / "scores.png")), cv2.COLOR_BGR2RGB).astype(float) / 255
    h, w, _ = img.shape
    left, right = img[h // 2, int(w * 0.25)], img[h // 2, int(w * 0.6)]
    assert left == pytest.approx(SKILL_COLOURS[2], abs=0.02) and right == pytest.approx(SKILL_COLOURS[3], abs=0.02)
    with pytest.raises(ValueError, match="scores must be"):
        plot_router_scores(t, scores[:, :7])


def test_similarity_and_trace_plots_write_pngs(tmp_path):
    fig = plot_similarity_matrices({"before": np.ones((8, 8)), "after": np.eye(8)}, path=tmp_path / "sim.png")
    titles = [ax.get_title() for ax in fig.axes[:2]]
    assert "+1.00" in titles[0] and "+0.00" in titles[1]  # mean off-diagonal similarity
    t = np.arange(10) * 0.1
    ee = np.zeros((10, 6))
    ee[:, 2] = np.linspace(0.1, 0.3, 10)
    plot_tcp_traces({"free": (t, ee, np.full(10, 0.02))}, mark_time=0.5, path=tmp_path / "tcp.png")
    for name in ("sim.png", "tcp.png"):
        assert cv2.imread(str(tmp_path / name)) is not None


@pytest.mark.parametrize("suffix", [".avi", ".mp4"])
def test_video_round_trip(tmp_path, suffix):
    rng = np.random.default_rng(0)
    static = rng.integers(0, 255, (6, 32, 32, 3), dtype=np.uint8)
    wrist = rng.integers(0, 255, (6, 32, 32, 3), dtype=np.uint8)
    path = write_video(static, wrist, [0, 0, 3, 3, -1, 7], tmp_path / f"v{suffix}", fps=5, scale=2)
    cap = cv2.VideoCapture(str(path))
    frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    ok, frame = cap.read()
    cap.release()
    assert ok and frames == 6 and frame.shape == (64, 128, 3)
    with pytest.raises(ValueError):
        write_video(static, wrist, [0], tmp_path / "bad.avi")
    with pytest.raises(ValueError):
        write_video(static, wrist, [0] * 6, tmp_path / "bad.gif")
