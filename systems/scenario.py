"""The scenario: everything the station builder needs, as typed dataclasses loaded from YAML.

Loaded with Drake's ``yaml_load_typed`` (as in Drake's hardware_sim), so a mistyped key is an
error, not a silently ignored setting. ``models/scenarios/default.yaml`` is the default scene.
"""


import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np
from pydrake.common.yaml import yaml_load_typed
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

from sdp_drake.models import MODELS_DIR


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message names the problem."""


@dataclass
class Pose:
    """A pose in its parent frame: translation (m) and roll-pitch-yaw (degrees).

    ``look_at``, when given, replaces ``rpy_deg`` for cameras: the camera's +z axis points from
    ``xyz`` to ``look_at`` with its image "up" as close to world +z as possible.
    """

    xyz: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    look_at: list[float] | None = None

    def transform(self) -> RigidTransform:
        p = np.asarray(self.xyz, float)
        if self.look_at is None:
            return RigidTransform(RollPitchYaw(np.radians(self.rpy_deg)), p)
        return RigidTransform(_look_at_rotation(p, np.asarray(self.look_at, float)), p)


def _look_at_rotation(eye: np.ndarray, target: np.ndarray) -> RotationMatrix:
    # Drake's camera frame: +x right, +y down, +z forward (the optical axis).
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(x) < 1e-6:  # looking straight down: pick image right = world -y
        x = np.array([0.0, -1.0, 0.0])
    x /= np.linalg.norm(x)
    return RotationMatrix(np.column_stack([x, np.cross(z, x), z]))


@dataclass
class CameraConfig:
    """An RGB-D camera. ``parent`` is ``world`` or the name of a body of the arm (e.g. the
    gripper's ``gripper_palm``); ``pose`` is the camera frame in that parent."""

    name: str = "static"
    parent: str = "world"
    pose: Pose = field(default_factory=Pose)
    width: int = 128
    height: int = 128
    fov_y_deg: float = 60.0
    depth: bool = True
    # Hold the depth image at the policy rate like the RGB: rendered every tick, read or not.
    # False: rendered only when something reads the port, from the state at that moment
    # (no policy here reads depth, and its render costs as much as the RGB's: docs/decisions.md).
    sample_depth: bool = False
    near: float = 0.02
    far: float = 3.0


@dataclass
class ObjectConfig:
    """A scene object: an SDF/URDF model, either welded (``fixed``) or free with a default
    pose (tasks randomise free objects at reset). ``name`` must be the model's name."""

    name: str = ""
    file: str = ""
    fixed: bool = False
    pose: Pose = field(default_factory=Pose)
    # Every visual's diffuse colour replaced by this [r, g, b] or [r, g, b, a] (0-1): one model
    # file serves many colours (randomised scenes). None: the file's own colours.
    rgba: list[float] | None = None


@dataclass
class Scenario:
    """The whole station. Times in seconds."""

    time_step: float = 0.004
    policy_period: float = 0.1
    controller_period: float = 0.01
    chunk_size: int = 10
    # Actions of each chunk the controller executes before the policy predicts the next one
    # (Diffusion Policy's action horizon); None: all of them.
    execute_steps: int | None = None
    arm_base: Pose = field(default_factory=Pose)
    home_q: list[float] = field(default_factory=lambda: [0.0, -1.9, 1.9, -1.57, -1.57, 0.0])
    table: str = "package://sdp_drake_models/scene/table.sdf"
    cameras: list[CameraConfig] = field(default_factory=list)
    objects: list[ObjectConfig] = field(default_factory=list)
    render_cameras: bool = True
    table_rgba: list[float] | None = None  # the table's colour instead of its file's
    # The renderer's light: a white headlight along each camera's view, as Drake's default, of
    # this intensity and [r, g, b] tint (randomised scenes vary both).
    light_intensity: float = 1.0
    light_rgb: list[float] = field(default_factory=lambda: [1.0, 1.0, 1.0])


DEFAULT_SCENARIO: Path = MODELS_DIR / "scenarios" / "default.yaml"


def load_scenario(path: str | Path = DEFAULT_SCENARIO) -> Scenario:
    """Load and check a scenario file; raises :class:`ScenarioError` naming the problem."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"scenario file not found: {path}")
    try:
        scenario = yaml_load_typed(schema=Scenario, filename=str(path))
    except RuntimeError as exc:  # Drake reports unknown or mistyped keys as RuntimeError
        raise ScenarioError(f"{path}: {str(exc).splitlines()[0]}") from None
    # Relative model paths are relative to this file's folder: made absolute here, so that the
    # station finds them whatever the current directory.
    folder = path.resolve().parent
    scenario.table = _anchored(scenario.table, folder)
    for obj in scenario.objects:
        obj.file = _anchored(obj.file, folder)
    check_scenario(scenario, origin=str(path))
    return scenario


def _anchored(url: str, folder: Path) -> str:
    """A plain relative path made absolute against ``folder``; URLs and absolute paths as they are."""
    if "://" in url or Path(url).expanduser().is_absolute():
        return url
    return str(folder / url)


def check_scenario(scenario: Scenario, origin: str = "scenario") -> None:
    """Reject settings that would fail later, far from their cause."""
    names = [c.name for c in scenario.cameras]
    for required in ("static", "wrist"):
        if required not in names:
            raise ScenarioError(f"{origin}: needs a camera named {required!r}, has {names}")
    for cam in scenario.cameras:
        if cam.width < 8 or cam.height < 8:
            raise ScenarioError(f"{origin}: camera {cam.name!r} image {cam.width}x{cam.height} is too small")
    if scenario.time_step <= 0 or scenario.policy_period < scenario.time_step:
        raise ScenarioError(f"{origin}: need 0 < time_step <= policy_period")
    if scenario.execute_steps is not None and not 1 <= scenario.execute_steps <= scenario.chunk_size:
        raise ScenarioError(f"{origin}: execute_steps must be in [1, chunk_size = {scenario.chunk_size}], "
                            f"got {scenario.execute_steps}")
    seen: set[str] = set()
    for obj in scenario.objects:
        if obj.name in seen:
            raise ScenarioError(f"{origin}: object {obj.name!r} appears twice")
        seen.add(obj.name)
        resolve_model_url(obj.file, origin=f"{origin}: object {obj.name!r}")
        _check_colour(obj.rgba, f"{origin}: object {obj.name!r}: rgba")
    resolve_model_url(scenario.table, origin=f"{origin}: table")
    _check_colour(scenario.table_rgba, f"{origin}: table_rgba")
    _check_colour(scenario.light_rgb, f"{origin}: light_rgb")
    if not scenario.light_intensity > 0:
        raise ScenarioError(f"{origin}: light_intensity must be > 0, got {scenario.light_intensity}")


def _check_colour(rgba: list[float] | None, origin: str) -> None:
    if rgba is not None and (len(rgba) not in (3, 4) or not all(0.0 <= c <= 1.0 for c in rgba)):
        raise ScenarioError(f"{origin}: expected [r, g, b] or [r, g, b, a] in 0-1, got {list(rgba)}")


PACKAGE_PREFIX = "package://sdp_drake_models/"


def resolve_model_url(url: str, origin: str = "", base: str | Path | None = None) -> Path:
    """The model file that a scenario's model entry names, which must exist. An entry may be
    ``package://sdp_drake_models/...`` (the bundled models), a ``file://`` URL (an absolute
    path, ``file:///home/me/cube.sdf``), or a plain path: absolute, ``~/...``, or relative to
    ``base``; :func:`load_scenario` makes relative paths relative to the scenario file's
    folder (as a relative path in any file is read), a scenario built in code (no ``base``)
    relative to the current directory. Raises FileNotFoundError (``origin`` names the entry)."""

    if url.startswith(PACKAGE_PREFIX):
        path = MODELS_DIR / url[len(PACKAGE_PREFIX):]
    elif url.startswith("file://"):
        parsed = urlparse(url)
        if parsed.netloc not in ("", "localhost"):
            raise FileNotFoundError(f"{origin}: {url}: a file:// URL names an absolute path, file:///...")
        path = Path(unquote(parsed.path))
    elif "://" in url:
        raise FileNotFoundError(f"{origin}: {url}: use {PACKAGE_PREFIX}..., file:///... or a path")
    else:
        path = Path(url).expanduser()
        path = path if path.is_absolute() or base is None else Path(base) / path
    if not path.is_file():
        raise FileNotFoundError(f"{origin}: model file not found: {url}" + ("" if str(path) == url else f" ({path})"))
    return path


def model_url(url: str, origin: str = "") -> str:
    """A URL for Drake's ``Parser.AddModels(url=...)``, which takes ``package://`` and
    ``file://`` URLs only: a package URL as it is, anything else as the absolute ``file://``
    URL of :func:`resolve_model_url`'s file."""
    return url if url.startswith("package://") else resolve_model_url(url, origin).resolve().as_uri()


def executed_steps(scenario: Scenario) -> int:
    """How many actions of each chunk the station's controller executes."""
    return scenario.chunk_size if scenario.execute_steps is None else int(scenario.execute_steps)


def scenario_fingerprint(scenario: Scenario) -> str:
    """A short hash of everything ``scenario`` sets (cameras, objects, light, steps): data
    collected under two fingerprints saw two stations. A model file given by path counts by its
    name, so that the same scenario hashes alike wherever the project is checked out."""
    fields = dataclasses.asdict(scenario)
    fields["table"] = _portable(scenario.table)
    for obj in fields["objects"]:
        obj["file"] = _portable(obj["file"])
    text = json.dumps(fields, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def scenario_json(scenario: Scenario) -> str:
    """``scenario`` as JSON text (every field; floats exact), read back by :func:`scenario_from_json`."""
    return json.dumps(dataclasses.asdict(scenario), sort_keys=True)


def scenario_from_json(text: str, origin: str = "stored scenario") -> Scenario:
    """The :class:`Scenario` of :func:`scenario_json`'s text (JSON is YAML), checked as a file is."""
    scenario = yaml_load_typed(schema=Scenario, data=text)
    check_scenario(scenario, origin=origin)
    return scenario


def _portable(url: str) -> str:
    return url if "://" in url else Path(url).name


def scenario_with(scenario: Scenario, **changes) -> Scenario:
    """A copy of ``scenario`` with top-level fields replaced (the original is untouched),
    checked like a loaded file."""
    changed = dataclasses.replace(scenario, **changes)
    check_scenario(changed, origin=f"scenario with {', '.join(f'{k}={v!r}' for k, v in changes.items())}")
    return changed
