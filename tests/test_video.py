"""The evaluation videos (``write_video``) are H.264 .mp4 files that a browser plays.

Decoded back with PyAV: codec h264, yuv420p, one frame per input frame, the composed size.
Played in headless Chromium, in real time (``evaluate_until``; a virtual-time budget can run
out before a busy machine has started the decoder): a page with an autoplaying, muted
``<video>``, asked for the video's ``currentTime`` until it has passed 1 s of the 3 s video
(measured: reached after 1.2-2.9 s of wall time), or for its error. The control is the MPEG-4
Part 2 file these videos used to be (OpenCV's ``mp4v``): Chromium refuses it (measured:
MediaError 4, MEDIA_ERR_SRC_NOT_SUPPORTED), so a reported time is evidence of a playable
file, not of a page that reports any number.

Chromium missing: a skip, which tests/conftest.py turns into a failure under CI.
"""

from __future__ import annotations

from pathlib import Path

import av
import cv2
import numpy as np
import pytest

from sdp_drake.analysis import write_video
from sdp_drake.browser import evaluate_until, find_chromium

FPS, FRAMES = 10, 30            # a 3 s video
PLAYED_S = 1.0                  # how far it must play

PAGE = '<!doctype html><html><body><video src="{src}" autoplay muted playsinline></video></body></html>\n'
# "error CODE" once the video failed, "time T" once it has played PLAYED_S, else null (asked again).
PLAYED = f"""(() => {{
  const v = document.querySelector("video");
  if (!v) return null;
  if (v.error) return "error " + v.error.code;
  return v.currentTime >= {PLAYED_S} ? "time " + v.currentTime.toFixed(3) : null;
}})()"""


def _frames(n: int = FRAMES) -> tuple[np.ndarray, np.ndarray]:
    """Static and wrist frames: a bright square moving across a dark image."""
    static = np.full((n, 64, 64, 3), 30, np.uint8)
    for i in range(n):
        static[i, 20:40, i:i + 20] = (220, 180, 40)
    return static, static[:, ::-1].copy()


@pytest.fixture(scope="module")
def chromium() -> str:
    """Chromium's path; a skip without it (a failure under CI: tests/conftest.py)."""
    path = find_chromium()
    if path is None:
        pytest.skip("headless Chromium is not installed (Debian: `bash scripts/install.sh --test`)")
    return path


def _played(chromium: str, video: Path, tmp_path: Path) -> str:
    """What a page playing ``video`` reports: "time T" or "error CODE" (TimeoutError: neither in 60 s)."""
    page = video.with_suffix(".html")
    page.write_text(PAGE.format(src=video.name))
    return evaluate_until(page, PLAYED, timeout_s=60, user_data_dir=tmp_path / f"profile_{video.stem}",
                          chromium=chromium)


def test_mp4_is_h264_with_every_frame(tmp_path):
    static, wrist = _frames()
    skills = [0] * 10 + [3] * 10 + [-1] * 10
    path = write_video(static, wrist, skills, tmp_path / "v.mp4", fps=FPS, scale=3)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        assert stream.codec_context.pix_fmt == "yuv420p"
        assert (stream.width, stream.height) == (64 * 2 * 3, 64 * 3)
        decoded = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(decoded) == FRAMES
    # The moving square is where it was drawn (lossy codec: compare coarsely, below the overlay bar).
    square = decoded[15][20 * 3 + 10:40 * 3 - 10, 15 * 3 + 10:35 * 3 - 10]
    assert np.abs(square.mean((0, 1)) - (220, 180, 40)).max() < 25
    assert decoded[15][100:180, 100:140].mean() < 60  # away from it: the dark background


def test_odd_sizes_are_padded_to_even(tmp_path):
    static, _ = _frames(3)
    path = write_video(static[:, :, :63], None, [0, 1, 2], tmp_path / "odd.mp4", fps=FPS, scale=1)
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert (stream.width, stream.height) == (64, 64)
        assert sum(1 for _ in container.decode(video=0)) == 3


def test_chromium_plays_the_mp4(chromium, tmp_path):
    static, wrist = _frames()
    video = write_video(static, wrist, [1] * FRAMES, tmp_path / "h264.mp4", fps=FPS)
    said = _played(chromium, video, tmp_path)
    assert said.startswith("time "), f"Chromium did not play {video.name}: {said}"
    assert PLAYED_S <= float(said.split()[1]) <= FRAMES / FPS, said


def test_chromium_refuses_mpeg4_part2(chromium, tmp_path):
    """The control: the old OpenCV mp4v file does not play, so the page's report means something."""
    static, wrist = _frames()
    video = tmp_path / "mp4v.mp4"
    frames = np.concatenate([static, wrist], axis=2)
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"mp4v"), float(FPS), (128, 64))
    for frame in frames:
        writer.write(frame)
    writer.release()
    said = _played(chromium, video, tmp_path)
    assert said.startswith("error"), said
