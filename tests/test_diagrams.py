"""Drawing diagrams: the station's SVG is valid XML naming its ports and subsystems, the depth
argument opens the diagram or not, and a missing ``dot`` is one clear error."""

import shutil
import xml.etree.ElementTree as ET

import pytest

from sdp_drake.diagrams import GraphvizNotFoundError, diagram_svg, dot_to_svg
from sdp_drake.systems.scenario import load_scenario
from sdp_drake.systems.station import build_station

needs_dot = pytest.mark.skipif(shutil.which("dot") is None, reason="Graphviz's dot is not installed")
SVG_NS = "{http://www.w3.org/2000/svg}"
EXPORTED = ["action_chunk", "chunk_id", "static_rgb", "static_depth", "wrist_rgb", "wrist_depth",
            "proprioception", "ee_pose", "controller_status", "plant_state", "body_poses"]
SUBSYSTEMS = ["controller", "plant", "scene_graph", "static_camera", "wrist_camera", "arm_state_select"]


@pytest.fixture(scope="module")
def station():
    return build_station(load_scenario())


def _texts(svg: str) -> set[str]:
    root = ET.fromstring(svg)
    assert root.tag == f"{SVG_NS}svg"
    return {"".join(el.itertext()).strip() for el in root.iter(f"{SVG_NS}text")}


@needs_dot
def test_station_svg_names_its_ports_and_subsystems(station):
    texts = _texts(diagram_svg(station.diagram))
    for port in EXPORTED:
        assert port in texts, port
    for name in SUBSYSTEMS:
        assert f"name={name}" in texts, name


@needs_dot
def test_depth_zero_draws_one_box(station):
    texts = _texts(diagram_svg(station.diagram, max_depth=0))
    assert {"action_chunk", "controller_status", "wrist_rgb"} <= texts
    assert not any(t.startswith("name=") and t != "name=station" for t in texts)


@needs_dot
def test_bad_source_reports_graphviz_message():
    with pytest.raises(RuntimeError, match="syntax error"):
        dot_to_svg("digraph { a -> }")


def test_missing_dot_is_a_clear_error():
    with pytest.raises(GraphvizNotFoundError, match="install Graphviz"):
        dot_to_svg("digraph { a -> b }", dot="no-such-graphviz-dot")
