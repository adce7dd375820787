"""A camera's RGB hold that can put off rendering until a frame turns out to be needed.

:class:`FrameHold` samples its camera at the policy rate exactly as a ``ZeroOrderHold`` would
(period, offset 0, the input evaluated from the state of the tick). While ``deferred`` it keeps
the plant's state of each tick instead of rendering: a mid-task scene (``--from-skill``)
records nothing before the expert starts its skill, yet about half of its simulated time is
that prefix, and rendering is a large part of a tick's cost (docs/data.md). When the recording
starts, :func:`deferred_frames` renders the tick's frame from the state held, in a second
context of the station: the image depends on the geometry's poses alone, so it is the frame
the hold would have sampled (tests/systems/test_frame_hold.py compares them).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem, State
from pydrake.systems.sensors import ImageRgba8U, RgbdSensor

if TYPE_CHECKING:
    from sdp_drake.systems.station import Station


class FrameHold(LeafSystem):
    """Holds ``sensor``'s colour image sampled every ``period`` s; see the module docstring."""

    def __init__(self, sensor: RgbdSensor, period: float, width: int, height: int, plant_state_size: int):
        super().__init__()
        self.sensor = sensor
        self.deferred = False  # set per episode (StepRecorder.reset); read by each sample
        self._image_input = self.DeclareAbstractInputPort("image", AbstractValue.Make(ImageRgba8U(width, height)))
        self._plant_state_input = self.DeclareVectorInputPort("plant_state", plant_state_size)
        self._image = self.DeclareAbstractState(AbstractValue.Make(ImageRgba8U(width, height)))
        self.DeclareStateOutputPort("image", self._image)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._sample)
        # The plant state of the last tick sampled while deferred. Kept outside the context, as
        # the recorder keeps its rows: it is read from a publish event, which sees only its own
        # system's context, and a rollout never rewinds a context.
        self.held_plant_state: np.ndarray | None = None

    def _sample(self, context: Context, state: State) -> None:
        if self.deferred:  # the plant's state is all a later render needs
            self.held_plant_state = np.array(self._plant_state_input.Eval(context), copy=True)
        else:
            state.get_mutable_abstract_state(self._image).set_value(self._image_input.Eval(context))


def set_deferred(station: Station, deferred: bool) -> None:
    """Defer (or resume) the sampling of every RGB hold of ``station``."""
    for hold in station.frame_holds.values():
        hold.deferred, hold.held_plant_state = deferred, None


def deferred_frames(station: Station) -> dict[str, np.ndarray]:
    """Each RGB hold's frame of the last tick it sampled while deferred, ``{port: (H, W, 3)
    uint8}``, rendered now in a second context of the station from the plant state it held."""
    from sdp_drake.systems.station import rgb_pixels

    if station.render_context is None:  # its own copy of the render engine and the plant state
        station.render_context = station.diagram.CreateDefaultContext()
    scratch = station.render_context
    plant_context = station.diagram.GetMutableSubsystemContext(station.plant, scratch)
    frames = {}
    for name, hold in station.frame_holds.items():
        if hold.held_plant_state is None:
            raise RuntimeError(f"the {name} hold has sampled no tick since it was deferred")
        station.plant.SetPositionsAndVelocities(plant_context, hold.held_plant_state)
        sensor = hold.sensor
        frames[name] = rgb_pixels(sensor.color_image_output_port().Eval(station.diagram.GetSubsystemContext(sensor, scratch)))
    return frames
