"""A scenario names its model files by package:// URL, by file:// URL or by a plain path
(relative to the scenario file's folder), and the station loads each of them."""

import numpy as np
import pytest
from pydrake.geometry import Role

from sdp_drake.models import MODELS_DIR
from sdp_drake.systems.scenario import (
    DEFAULT_SCENARIO,
    ObjectConfig,
    Pose,
    load_scenario,
    model_url,
    resolve_model_url,
    scenario_with,
)
from sdp_drake.systems.station import build_station

BLOCK = MODELS_DIR / "objects" / "red_block.sdf"


def _copy_block(folder, name):
    """The bundled red block as a model of the user's own, named ``name``."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.sdf"
    path.write_text(BLOCK.read_text().replace('"red_block"', f'"{name}"'))
    return path


def _diffuse(station, name):
    inspector = station.scene_graph.model_inspector()
    body = station.plant.GetBodyByName(name, station.objects[name])
    (geometry,) = station.plant.GetVisualGeometriesForBody(body)
    return inspector.GetProperties(geometry, Role.kIllustration).GetProperty("phong", "diffuse").rgba


def test_relative_and_file_url_models_load_from_any_directory(tmp_path, monkeypatch):
    relative = _copy_block(tmp_path / "scenes" / "my_models", "my_block")
    absolute = _copy_block(tmp_path / "elsewhere", "my_other_block")
    scenario_file = tmp_path / "scenes" / "mine.yaml"
    scenario_file.write_text(DEFAULT_SCENARIO.read_text() + (
        '  - {name: my_block, file: "my_models/my_block.sdf", pose: {xyz: [0.3, 0.2, 0.0225]}}\n'
        f'  - {{name: my_other_block, file: "{absolute.as_uri()}", rgba: [0.1, 0.2, 0.9], '
        'pose: {xyz: [0.3, -0.2, 0.0225]}}\n'))
    monkeypatch.chdir(tmp_path / "elsewhere")  # not the scenario's folder: relative means relative to the file
    scenario = load_scenario(scenario_file)
    assert resolve_model_url(scenario.objects[-2].file) == relative
    station = build_station(scenario_with(scenario, render_cameras=False))
    plant = station.plant
    for name, xyz in (("my_block", [0.3, 0.2, 0.0225]), ("my_other_block", [0.3, -0.2, 0.0225])):
        assert plant.HasModelInstanceNamed(name)
        body = plant.GetBodyByName(name, station.objects[name])
        assert np.allclose(plant.GetDefaultFloatingBaseBodyPose(body).translation(), xyz)
    assert np.allclose(_diffuse(station, "my_block"), [0.85, 0.1, 0.1, 1.0])  # the file's own colour
    assert np.allclose(_diffuse(station, "my_other_block"), [0.1, 0.2, 0.9, 1.0])  # recoloured


def test_model_url_gives_drake_urls(tmp_path, monkeypatch):
    path = _copy_block(tmp_path, "cube")
    monkeypatch.chdir(tmp_path)
    package = "package://sdp_drake_models/objects/red_block.sdf"
    assert model_url(package) == package
    assert model_url("cube.sdf") == model_url(str(path)) == model_url(path.as_uri()) == path.resolve().as_uri()
    # A scenario built in code, with a path relative to the current directory, passes the checks.
    scenario = scenario_with(load_scenario(), objects=[ObjectConfig(name="cube", file="cube.sdf", pose=Pose())])
    assert scenario.objects[0].file == "cube.sdf"


@pytest.mark.parametrize("url, named", [
    ("no_such.sdf", "no_such.sdf"),
    ("file:///no/such/cube.sdf", "/no/such/cube.sdf"),
    ("file://host/cube.sdf", "file:///"),
    ("https://example.com/cube.sdf", "package://sdp_drake_models/"),
])
def test_a_bad_model_entry_is_named(tmp_path, url, named):
    scenario_file = tmp_path / "bad.yaml"
    scenario_file.write_text(DEFAULT_SCENARIO.read_text() + f'  - {{name: cube, file: "{url}"}}\n')
    with pytest.raises(FileNotFoundError, match=named) as info:
        load_scenario(scenario_file)
    assert "'cube'" in str(info.value)


def test_the_fingerprint_is_the_stations_not_the_checkouts(tmp_path):
    from sdp_drake.systems.scenario import scenario_fingerprint

    text = DEFAULT_SCENARIO.read_text()
    a, b = tmp_path / "a", tmp_path / "b"
    for folder in (a, b):  # one scenario with a model by relative path, in two folders
        _copy_block(folder, "my_block")
        (folder / "s.yaml").write_text(text + "  - {name: my_block, file: my_block.sdf, pose: {xyz: [0.5, 0.2, 0.0225]}}\n")
    assert "my_block" in [o.name for o in load_scenario(a / "s.yaml").objects]
    assert scenario_fingerprint(load_scenario(a / "s.yaml")) == scenario_fingerprint(load_scenario(b / "s.yaml"))
    default = load_scenario()
    moved = load_scenario()
    moved.cameras[0].fov_y_deg += 1.0
    assert scenario_fingerprint(moved) != scenario_fingerprint(default)
    assert scenario_fingerprint(load_scenario()) == scenario_fingerprint(default)  # a load is deterministic
