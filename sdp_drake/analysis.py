"""Analysis helpers for evaluations: skill timelines, skill agreement, mutual information,
videos with the skill overlaid, and mean +- std tables.

numpy / matplotlib / OpenCV / scipy / PyAV only (no Drake, no torch), so notebooks and the evaluator
share them. Skill labels are ids in :data:`sdp_drake.skills.SKILLS` order; ``-1`` means
"unknown" (no skill, e.g. a variant without a router, or a tick the ground truth does not
cover) and is left out of agreement and mutual information.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from sdp_drake.skills import NUM_SKILLS, SKILLS

# One colour per skill (tab10 without grey), stable across every figure and video.
SKILL_COLOURS: tuple[tuple[float, float, float], ...] = (
    (0.122, 0.467, 0.706), (1.000, 0.498, 0.055), (0.173, 0.627, 0.173), (0.839, 0.153, 0.157),
    (0.580, 0.404, 0.741), (0.549, 0.337, 0.294), (0.890, 0.467, 0.761), (0.737, 0.741, 0.133),
)


# -- skill timelines ----------------------------------------------------------------------

def _runs(skills: np.ndarray) -> list[tuple[int, int, int]]:
    """Maximal runs of equal labels: (start index, end index exclusive, label)."""
    out = []
    start = 0
    for i in range(1, len(skills) + 1):
        if i == len(skills) or skills[i] != skills[start]:
            out.append((start, i, int(skills[start])))
            start = i
    return out


def plot_skill_timeline(times: Sequence[float], skills: Sequence[int], gt_skills: Sequence[int] | None = None,
                        path: str | Path | None = None, title: str | None = None):
    """The primitive skill against time, as coloured bands on a skill-name axis.

    ``skills[i]`` holds from ``times[i]`` to ``times[i + 1]`` (the last one for the median
    step). With ``gt_skills`` (same length; -1 where unknown), a second panel shows the
    ground truth on the same axes. Saved as PNG when ``path`` is given; returns the Figure.
    """
    plt = _pyplot()
    t = np.asarray(times, float)
    lanes = [("policy", np.asarray(skills, int))]
    if gt_skills is not None:
        lanes.append(("ground truth", np.asarray(gt_skills, int)))
    for name, s in lanes:
        if s.shape != t.shape:
            raise ValueError(f"{name} skills have {s.shape[0] if s.ndim else 0} entries, times {t.shape[0]}")
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.1
    ends = np.append(t[1:], t[-1] + dt) if len(t) else t
    fig, axes = plt.subplots(len(lanes), 1, figsize=(9, 2.2 * len(lanes) + 0.6), sharex=True, squeeze=False)
    for ax, (name, s) in zip(axes[:, 0], lanes):
        for a, b, k in _runs(s):
            if k < 0:
                continue
            ax.barh(k, ends[b - 1] - t[a], left=t[a], height=0.8, color=SKILL_COLOURS[k % len(SKILL_COLOURS)],
                    edgecolor="none")
        ax.set_yticks(range(NUM_SKILLS))
        ax.set_yticklabels(SKILLS, fontsize=8)
        ax.set_ylim(-0.6, NUM_SKILLS - 0.4)
        ax.invert_yaxis()
        ax.set_ylabel(name, fontsize=9)
        ax.grid(axis="x", alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    if title:
        axes[0, 0].set_title(title, fontsize=10)
    return _finish(fig, path)


def _pyplot():
    """matplotlib.pyplot, on the Agg backend unless the caller (a notebook) chose one already."""
    import sys

    import matplotlib

    if "matplotlib.pyplot" not in sys.modules:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(fig, path: str | Path | None, tight: bool = True):
    """Lay out ``fig``; save it as PNG and close it when ``path`` is given. Returns it.

    ``tight=False`` for figures whose layout tight_layout cannot handle (a colour bar shared by
    several axes): they are cropped to their content when saved instead."""
    if tight:
        fig.tight_layout()
    if path is not None:
        fig.savefig(str(path), dpi=100, bbox_inches=None if tight else "tight")
        _pyplot().close(fig)
    return fig


def plot_router_scores(times: Sequence[float], scores: np.ndarray, path: str | Path | None = None,
                       title: str | None = None):
    """The router's 8 skill probabilities against time, stacked (they sum to 1 at each tick);
    the chosen skill is the widest band at each time."""
    plt = _pyplot()
    t, p = np.asarray(times, float), np.asarray(scores, float)
    if p.shape != (len(t), NUM_SKILLS):
        raise ValueError(f"scores must be (len(times), {NUM_SKILLS}), got {p.shape}")
    fig, ax = plt.subplots(figsize=(9, 3))
    ax.stackplot(t, p.T, labels=SKILLS, colors=SKILL_COLOURS)
    ax.set_xlim(t[0] if len(t) else 0, t[-1] if len(t) else 1)
    ax.set_ylim(0, 1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("router probability")
    ax.legend(loc="center left", bbox_to_anchor=(1.0, 0.5), fontsize=8, frameon=False)
    if title:
        ax.set_title(title, fontsize=10)
    return _finish(fig, path)


def cosine_similarity_matrix(x: np.ndarray) -> np.ndarray:
    """(n, n) cosine similarities of the rows of ``x`` (e.g. the 8 skill prompts p)."""
    x = np.asarray(x, float)
    u = x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)
    return u @ u.T


def plot_similarity_matrices(matrices: dict[str, np.ndarray], path: str | Path | None = None):
    """Side-by-side heat maps of skill-by-skill similarity matrices (e.g. prompts before and
    after training), on one colour scale from -1 to 1, with the mean off-diagonal value."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(matrices), figsize=(4.6 * len(matrices), 4.2), squeeze=False)
    image = None
    for ax, (name, m) in zip(axes[0], matrices.items()):
        m = np.asarray(m, float)
        image = ax.imshow(m, vmin=-1, vmax=1, cmap="RdBu_r")
        off = m[~np.eye(len(m), dtype=bool)]
        ax.set_title(f"{name}\nmean off-diagonal {off.mean():+.2f}", fontsize=10)
        ax.set_xticks(range(len(m)))
        ax.set_yticks(range(len(m)))
        ax.set_xticklabels(SKILLS[: len(m)], rotation=60, ha="right", fontsize=7)
        ax.set_yticklabels(SKILLS[: len(m)], fontsize=7)
    fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8)
    return _finish(fig, path, tight=False)


def plot_tcp_traces(runs: dict[str, tuple[Sequence[float], np.ndarray, np.ndarray]], mark_time: float | None = None,
                    path: str | Path | None = None, title: str | None = None):
    """TCP height and gripper opening against time for several rollouts of one scene, e.g. with
    and without a forced skill. ``runs[name] = (times, ee_pose (N x 6), gripper opening (N))``;
    ``mark_time`` draws a vertical line (the moment a skill was forced)."""
    plt = _pyplot()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 4.5), sharex=True)
    for name, (t, ee, grip) in runs.items():
        top.plot(t, np.asarray(ee)[:, 2], label=name)
        bottom.plot(t, np.asarray(grip) * 100, label=name)
    for ax in (top, bottom):
        if mark_time is not None:
            ax.axvline(mark_time, color="k", ls="--", lw=0.8)
        ax.grid(alpha=0.3)
    top.set_ylabel("TCP height (m)")
    bottom.set_ylabel("gripper opening (cm)")
    bottom.set_xlabel("time (s)")
    top.legend(fontsize=8)
    if title:
        top.set_title(title, fontsize=10)
    return _finish(fig, path)


# -- agreement and mutual information -----------------------------------------------------

def _valid_pairs(a: Sequence[int], b: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    a, b = np.asarray(a, int).ravel(), np.asarray(b, int).ravel()
    if a.shape != b.shape:
        raise ValueError(f"labelings differ in length: {a.shape[0]} vs {b.shape[0]}")
    keep = (a >= 0) & (b >= 0)
    return a[keep], b[keep]


def confusion_matrix(pred: Sequence[int], gt: Sequence[int], n: int = NUM_SKILLS) -> np.ndarray:
    """``C[i, j]`` = number of ticks with predicted label i and ground truth j (-1s skipped)."""
    p, g = _valid_pairs(pred, gt)
    n = max(n, int(p.max(initial=-1)) + 1, int(g.max(initial=-1)) + 1)
    C = np.zeros((n, n), dtype=np.int64)
    np.add.at(C, (p, g), 1)
    return C


def skill_agreement(pred: Sequence[int], gt: Sequence[int]) -> tuple[float, dict[int, int]]:
    """Accuracy of ``pred`` against ``gt`` after the best one-to-one relabelling of ``pred``.

    The router's skills are learned from language prompts, not from our labels, so its
    skill 3 may do what the expert calls skill 5: the Hungarian algorithm
    (``scipy.optimize.linear_sum_assignment``) on the confusion matrix picks the mapping
    predicted -> ground truth that maximises agreement. Returns (accuracy, mapping); the
    mapping only lists predicted labels that occur. NaN accuracy when no tick is labelled.
    """
    from scipy.optimize import linear_sum_assignment

    C = confusion_matrix(pred, gt)
    total = int(C.sum())
    if total == 0:
        return float("nan"), {}
    rows, cols = linear_sum_assignment(C, maximize=True)
    used = set(np.nonzero(C.sum(1))[0].tolist())
    mapping = {int(r): int(c) for r, c in zip(rows, cols) if int(r) in used}
    return float(C[rows, cols].sum()) / total, mapping


def _entropy(counts: np.ndarray) -> float:
    p = counts[counts > 0] / counts.sum()
    return float(-(p * np.log(p)).sum())


def normalized_mutual_information(a: Sequence[int], b: Sequence[int]) -> float:
    """NMI(a, b) = I(a; b) / ((H(a) + H(b)) / 2), the arithmetic-mean normalisation
    (scikit-learn's default). 1.0 when both labelings are constant (nothing to tell apart,
    as scikit-learn does); -1 labels are skipped; NaN when nothing is left."""
    x, y = _valid_pairs(a, b)
    if x.size == 0:
        return float("nan")
    _, xi = np.unique(x, return_inverse=True)
    _, yi = np.unique(y, return_inverse=True)
    joint = np.zeros((xi.max() + 1, yi.max() + 1))
    np.add.at(joint, (xi, yi), 1.0)
    hx, hy = _entropy(joint.sum(1)), _entropy(joint.sum(0))
    if hx == 0.0 and hy == 0.0:
        return 1.0
    pxy = joint / joint.sum()
    px, py = pxy.sum(1, keepdims=True), pxy.sum(0, keepdims=True)
    nz = pxy > 0
    mi = float((pxy[nz] * np.log(pxy[nz] / (px @ py)[nz])).sum())
    return float(np.clip(mi / ((hx + hy) / 2.0), 0.0, 1.0))


# -- videos -------------------------------------------------------------------------------

def write_video(frames_static: Sequence[np.ndarray], frames_wrist: Sequence[np.ndarray] | None,
                skills: Sequence[int], path: str | Path, fps: int = 10, scale: int = 3) -> Path:
    """The static and wrist camera side by side, upscaled ``scale`` x, with the skill name
    (and its colour) written on each frame. RGB uint8 frames in; out, by the suffix of
    ``path``: ``.mp4`` as H.264 (libx264 through PyAV, yuv420p, so browsers and Jupyter play
    it; an odd width or height gets one black column or row) or ``.avi`` as MJPG (OpenCV).
    Returns ``path``."""
    import cv2

    path = Path(path)
    if path.suffix.lower() not in (".mp4", ".avi"):
        raise ValueError(f"video {path}: use a .mp4 or .avi file name")
    n = len(frames_static)
    if n == 0 or len(skills) != n or (frames_wrist is not None and len(frames_wrist) != n):
        raise ValueError(f"video {path}: need equally many (>0) frames and skills, got {n} static, "
                         f"{'-' if frames_wrist is None else len(frames_wrist)} wrist, {len(skills)} skills")

    def compose(i: int) -> np.ndarray:
        """Frame ``i`` with its overlay, RGB."""
        parts = [np.asarray(frames_static[i])[:, :, :3]]
        if frames_wrist is not None:
            w = np.asarray(frames_wrist[i])[:, :, :3]
            if w.shape[0] != parts[0].shape[0]:
                w = cv2.resize(w, (round(w.shape[1] * parts[0].shape[0] / w.shape[0]), parts[0].shape[0]))
            parts.append(w)
        img = np.concatenate(parts, axis=1).astype(np.uint8)
        img = cv2.resize(img, (img.shape[1] * scale, img.shape[0] * scale), interpolation=cv2.INTER_NEAREST)
        k = int(skills[i])
        label = SKILLS[k] if 0 <= k < NUM_SKILLS else "-"
        colour = tuple(int(255 * c) for c in SKILL_COLOURS[k % len(SKILL_COLOURS)]) if k >= 0 else (200, 200, 200)
        cv2.rectangle(img, (0, 0), (img.shape[1], 28), (0, 0, 0), -1)
        cv2.putText(img, f"{i / fps:5.1f}s  {label}", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, colour, 2, cv2.LINE_AA)
        return img

    if path.suffix.lower() == ".mp4":
        _write_h264(path, (compose(i) for i in range(n)), fps)
        return path
    first = compose(0)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), float(fps), (first.shape[1], first.shape[0]))
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot write {path} with codec MJPG")
    try:
        writer.write(cv2.cvtColor(first, cv2.COLOR_RGB2BGR))
        for i in range(1, n):
            writer.write(cv2.cvtColor(compose(i), cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
    return path


def _write_h264(path: Path, frames: Iterator[np.ndarray], fps: int) -> None:
    """RGB uint8 frames of one size into an H.264 .mp4 (yuv420p, its moov atom first so a
    browser starts playing before the whole file has arrived)."""
    import av

    with av.open(str(path), mode="w", options={"movflags": "+faststart"}) as container:
        stream = None
        for img in frames:
            img = np.pad(img, ((0, img.shape[0] % 2), (0, img.shape[1] % 2), (0, 0)))  # yuv420p: even sizes
            if stream is None:
                stream = container.add_stream("libx264", rate=fps)
                stream.height, stream.width = img.shape[:2]
                stream.pix_fmt = "yuv420p"
            container.mux(stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")))
        if stream is not None:
            container.mux(stream.encode(None))


# -- tables -------------------------------------------------------------------------------

def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (ddof=1; 0 for a single value) of ``values``."""
    v = np.asarray(values, float)
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def format_mean_std(values: Sequence[float], percent: bool = True, digits: int = 1) -> str:
    """``"83.3 ± 4.2"`` (percent) or ``"3.41 ± 0.12"``; a single value has no ``±`` part."""
    m, s = mean_std(values)
    k = 100.0 if percent else 1.0
    if np.isnan(m):
        return "-"
    return f"{m * k:.{digits}f}" if len(values) == 1 else f"{m * k:.{digits}f} ± {s * k:.{digits}f}"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub-flavoured Markdown table; the first column left-aligned, the rest right."""
    def line(cells: Sequence[object]) -> str:
        return "| " + " | ".join(str(c) for c in cells) + " |"

    align = ["---"] + ["---:"] * (len(header) - 1)
    for row in rows:
        if len(row) != len(header):
            raise ValueError(f"row {list(row)} has {len(row)} cells, the header {len(header)}")
    return "\n".join([line(header), line(align), *(line(r) for r in rows)]) + "\n"


def print_report(text: str, out: str | None) -> int:
    """A CLI's Markdown report: printed, and written to ``out`` too where given; exit status 0."""
    if out:
        Path(out).write_text(text + "\n")
    print(text)
    return 0
