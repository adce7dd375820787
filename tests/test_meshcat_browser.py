"""A saved Meshcat recording, opened in headless Chromium: the 3D scene is drawn (the arm is on
the canvas, in its own colour) and the recorded animation advances.

The recording is a few simulated seconds of the scripted expert opening the drawer, written by
``run_episode(..., meshcat_html=...)`` (Drake's self-contained ``Meshcat.StaticHtml()``). It is
opened once in headless Chromium and paused at chosen times of its animation
(``browser.meshcat_seek``), so:

* an early screenshot (0.3 s) shows the arm near its start pose,
* a late one (the end of the 3 s animation) shows its final pose, and
* the same two moments again are the control: each must be (nearly) identical to the first,
  so the difference between early and late is the arm moving, not rendering noise.

What counts as "the arm": pixels whose colour is nearest to the URDF's ``ur_blue`` material
(the UR5e's blue joint housings and forearm) among every material in the scene, and within
a few degrees of it. No other object has that colour: the nearest one, the blue block, is
16.6 degrees away as an RGB direction (more saturated, more violet), and the table, the
cabinet, the bin, the plate, Meshcat's grey background and grid are far away. Diffuse
lighting scales a surface's colour (it keeps its RGB direction); a specular highlight adds
white, which moves most colours towards the palette's neutral entry and could bring a bright
spot on the blue block to 7 degrees of ``ur_blue`` at worst: a few pixels of a 45 mm cube,
none after the opening below (measured: 0), against hundreds required. So blue-arm pixels are
independent evidence that the arm's meshes were drawn, and where they are says where it is.
One thing in an empty Meshcat scene comes close: the z axis of its axes triad at the origin, a
line one or two pixels wide in light blue; a 3x3 morphological opening of the mask removes
lines that thin and keeps the arm's links (tens of pixels wide at this zoom).

The station sets Meshcat's camera (``station.MESHCAT_CAMERA``, through ``SetCameraPose``,
which the static HTML replays), so the arm fills more of the 800x600 canvas than in Meshcat's
default far view. The control for that is the same recording with its camera commands taken
out: Meshcat's default view, with about a quarter of the arm-blue pixels.

Chromium missing: a failure when ``CI=true`` (``bash scripts/install.sh --test`` installs it),
a skip otherwise.
"""

from __future__ import annotations

import base64
import os
import re
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pytest

from sdp_drake.browser import MESHCAT_READY, find_chromium, meshcat_seek, screenshot_page
from sdp_drake.models import ARM_URDF, MODELS_DIR
from sdp_drake.systems.station import MESHCAT_CAMERA

WIDTH, HEIGHT = 800, 600
EARLY_S = 0.3                   # the early screenshot's time in the animation; the late one is its end
RECORDING_S = 3.0               # simulated seconds: the expert translates towards the drawer from t=0
MATCH_DEG = 8.0                 # a pixel is arm-blue within this angle of ur_blue (half the gap to the blue block)
MIN_ARM_PX = 300                # arm-blue pixels each screenshot must show (measured: 1982 early, 1045 late)
MIN_MOVED_PX = 300              # arm-blue pixels that must differ between early and late (measured: 2139)
MAX_CONTROL_PX = 20             # pixels two late screenshots may differ by (measured: 0)
FRAMING_GAIN = 2.0              # framed / default-view arm-blue pixels, at least (measured: 1982 / 486 = 4.1)
# One command of a Meshcat recording: msgpack bytes in a data URL, handed to the viewer.
COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)\s*'
                     r'\.then\(res => res\.arrayBuffer\(\)\)\s*'
                     r'\.then\(buffer => viewer\.handle_command_bytearray\(new Uint8Array\(buffer\)\)\);\n?')


def _arm_colour(name: str = "ur_blue") -> np.ndarray:
    """The RGB of one of the arm's URDF materials."""
    rgba = ET.parse(ARM_URDF).getroot().find(f"material[@name='{name}']/color").get("rgba")
    return np.array([float(v) for v in rgba.split()[:3]])


def _scene_palette() -> dict[str, np.ndarray]:
    """Every material colour in the scene: the arm's URDF materials, every object's and the
    table's SDF diffuse colours, and neutral grey for Meshcat's background and grid."""
    root = ET.parse(ARM_URDF).getroot()
    palette = {m.get("name"): np.array([float(v) for v in m.find("color").get("rgba").split()[:3]])
               for m in root.iter("material") if m.find("color") is not None}
    for sdf in sorted([*(MODELS_DIR / "objects").glob("*.sdf"), *(MODELS_DIR / "scene").glob("*.sdf")]):
        for i, diffuse in enumerate(re.findall(r"<diffuse>([^<]+)</diffuse>", sdf.read_text())):
            palette[f"{sdf.stem}#{i}"] = np.array([float(v) for v in diffuse.split()[:3]])
    palette["neutral"] = np.ones(3)
    return palette


def _unit(rgb: np.ndarray) -> np.ndarray:
    return rgb / np.maximum(np.linalg.norm(rgb, axis=-1, keepdims=True), 1e-9)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip((_unit(a) * _unit(b)).sum(-1), -1.0, 1.0)))


def _arm_mask(image: np.ndarray) -> np.ndarray:
    """Pixels nearest (as an RGB direction, so whatever the shading) to ur_blue among the
    scene's materials, and within MATCH_DEG of it, in blobs at least 3x3 pixels (not Meshcat's
    thin axis lines); dark pixels carry no colour and are left out."""
    palette = _scene_palette()
    names = list(palette)
    refs = _unit(np.stack([palette[n] for n in names]))
    cos = _unit(image.astype(float)) @ refs.T
    nearest = cos.argmax(-1)
    angle = np.degrees(np.arccos(np.clip(cos.max(-1), -1.0, 1.0)))
    mask = (nearest == names.index("ur_blue")) & (angle < MATCH_DEG) & (image.max(-1) > 40)
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)).astype(bool)


def _read_rgb(png: Path) -> np.ndarray:
    bgr = cv2.imread(str(png), cv2.IMREAD_COLOR)
    assert bgr is not None, f"{png} is not a readable PNG"
    return bgr[:, :, ::-1]


def _changed(a: np.ndarray, b: np.ndarray) -> int:
    """Pixels whose colour differs by more than 30 levels in some channel."""
    return int((np.abs(a.astype(int) - b.astype(int)).max(-1) > 30).sum())


@pytest.fixture(scope="module")
def chromium() -> str:
    path = find_chromium()
    if path is None:
        message = "headless Chromium is not installed (Debian: `bash scripts/install.sh --test`)"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{message}; CI must install it")
        pytest.skip(message)
    return path


@pytest.fixture(scope="module")
def recording(chromium, tmp_path_factory) -> Path:
    """Three simulated seconds of the scripted expert reaching for the drawer, as Meshcat HTML."""
    from pydrake.geometry import Meshcat

    from sdp_drake.systems.rollout import build_closed_loop, expert_factory, run_episode
    from sdp_drake.systems.tasks import load_task, sample_instance

    html = tmp_path_factory.mktemp("meshcat") / "recording.html"
    loop = build_closed_loop(policy_factory=expert_factory, meshcat=Meshcat())
    run_episode(loop, sample_instance(load_task("open_drawer"), 0), meshcat_html=html, time_limit=RECORDING_S)
    assert html.stat().st_size > 100_000  # the scene's meshes and the animation
    return html


def _commands(html: str) -> list[bytes]:
    return [base64.b64decode(m.group(1)) for m in COMMAND.finditer(html)]


def _is_camera_command(command: bytes) -> bool:
    return b"/Cameras/default" in command or b"set_target" in command


def _msgpack_floats(values) -> bytes:
    """A msgpack array of float64s, as Meshcat packs a 3-vector."""
    return bytes([0x90 | len(values)]) + b"".join(b"\xcb" + struct.pack(">d", v) for v in values)


def _shots(html: Path, times: dict[str, float | None], out: Path, chromium: str) -> dict[str, np.ndarray]:
    """Screenshots of the recording paused at each of ``times`` (seconds; None: its end), in order."""
    pngs = {name: out / f"{name}.png" for name in times}
    screenshot_page(html, {pngs[name]: meshcat_seek(t) for name, t in times.items()}, ready=MESHCAT_READY,
                    width=WIDTH, height=HEIGHT, timeout_s=120, user_data_dir=out / "profile", chromium=chromium)
    return {name: _read_rgb(png) for name, png in pngs.items()}


@pytest.fixture(scope="module")
def shots(chromium, recording, tmp_path_factory) -> dict[str, np.ndarray]:
    """The recording paused early, at its end, back early and at its end again: the control."""
    times = {"early": EARLY_S, "late": None, "early_again": EARLY_S, "late_again": None}
    return _shots(recording, times, tmp_path_factory.mktemp("shots"), chromium)


def test_ur_blue_is_the_arms_own_colour():
    """The colour the other tests look for belongs to the arm and to nothing else in the scene."""
    palette = _scene_palette()
    ur_blue = _arm_colour("ur_blue")
    others = {n: c for n, c in palette.items() if n != "ur_blue"}
    nearest = min(others, key=lambda n: _angle_deg(ur_blue, others[n]))
    assert _angle_deg(ur_blue, others[nearest]) >= 2 * MATCH_DEG, nearest


def test_the_scene_and_the_arm_are_drawn(shots):
    for name, image in shots.items():
        assert image.shape == (HEIGHT, WIDTH, 3), name
        packed = image.astype(np.int32) @ np.array([1 << 16, 1 << 8, 1], dtype=np.int32)
        colours = len(np.unique(packed))
        assert image.std() > 10 and colours > 100, f"{name}: a blank canvas ({colours} colours, std {image.std():.1f})"
        arm = int(_arm_mask(image).sum())
        assert arm >= MIN_ARM_PX, f"{name}: {arm} arm-blue pixels (want >= {MIN_ARM_PX}): the arm was not drawn"


def test_the_animation_advances(shots):
    early, late, again = (shots[k] for k in ("early", "late", "late_again"))
    for a, b in ((early, shots["early_again"]), (late, again)):
        control = _changed(a, b)
        assert control <= MAX_CONTROL_PX, f"two screenshots of the same moment differ in {control} pixels"
    moved = int((_arm_mask(early) ^ _arm_mask(late)).sum())
    changed = _changed(early, late)
    assert moved >= MIN_MOVED_PX and changed >= 5 * MIN_MOVED_PX, (
        f"the arm did not move between {EARLY_S} s and the end: {moved} arm-blue pixels and "
        f"{changed} pixels in all changed (control: {control})")


def test_the_recording_opens_at_the_stations_camera(recording):
    """The saved HTML sets Meshcat's camera to MESHCAT_CAMERA, in three.js's y-up frame
    (x, z, -y): the camera's position and the orbit controls' target."""
    camera = [c for c in _commands(recording.read_text()) if _is_camera_command(c)]
    (x, y, z), (tx, ty, tz) = MESHCAT_CAMERA
    assert any(b"position" in c and _msgpack_floats([x, z, -y]) in c for c in camera), camera
    assert any(b"set_target" in c and _msgpack_floats([tx, tz, -ty]) in c for c in camera), camera


def test_the_view_is_framed_on_the_arm(chromium, recording, shots, tmp_path):
    """The arm fills the view: many more arm-blue pixels than in the same recording opened at
    Meshcat's default camera (its camera commands taken out)."""
    text = recording.read_text()
    default_view = COMMAND.sub(lambda m: "" if _is_camera_command(base64.b64decode(m.group(1))) else m.group(0), text)
    assert len(default_view) < len(text)
    control = tmp_path / "default_view.html"
    control.write_text(default_view)
    image = _shots(control, {"default_view": EARLY_S}, tmp_path, chromium)["default_view"]
    framed, default = int(_arm_mask(shots["early"]).sum()), int(_arm_mask(image).sum())
    assert default >= 50, f"the default view shows no arm ({default} arm-blue pixels)"
    assert framed >= FRAMING_GAIN * default, f"{framed} arm-blue pixels framed, {default} in the default view"
