"""A camera's RGB hold that renders a tick's frame only when something reads it.

:class:`FrameHold` samples its camera at the policy rate as a ``ZeroOrderHold`` would (period,
offset 0, the state of the tick), but what it holds is the plant's state of the tick, not the
image: its output renders that state's frame on first read, in a second context of the station
(the image depends on the geometry's poses alone), and Drake caches it until the next sample. So
a learned policy, which reads the cameras once per chunk, renders one tick in ten; a mid-task
scene renders nothing before its first recorded tick; and an evaluation that keeps no frames
renders only what the policy reads. ``eager`` renders every tick in the main context, as a
``ZeroOrderHold`` of the camera did: the reference that tests/systems/test_frame_hold.py compares
the lazy frames with, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem, State
from pydrake.systems.sensors import ImageRgba8U, RgbdSensor

if TYPE_CHECKING:
    from sdp_drake.systems.station import Station


class FrameHold(LeafSystem):
    """Holds ``sensor``'s colour image of each tick of ``period`` s; see the module docstring."""

    def __init__(self, sensor: RgbdSensor, period: float, width: int, height: int, plant_state_size: int):
        super().__init__()
        self.sensor = sensor
        self.eager = False  # render at every sample, in the main context (the reference)
        # set by build_station: whose second context renders. A weak reference: the diagram (C++)
        # owns this system, so a strong one would be a cycle Python's collector cannot see
        self.station_ref: Callable[[], Station | None] = lambda: None
        self._blank = ImageRgba8U(width, height)
        self._image_input = self.DeclareAbstractInputPort("image", AbstractValue.Make(ImageRgba8U(width, height)))
        self._plant_state_input = self.DeclareVectorInputPort("plant_state", plant_state_size)
        # [sampled (0 before the first tick), plant state of the last tick]
        self._held = self.DeclareDiscreteState(plant_state_size + 1)
        self._image = self.DeclareAbstractState(AbstractValue.Make(ImageRgba8U(width, height)))  # eager's
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._sample)
        self.DeclareAbstractOutputPort(
            "image", lambda: AbstractValue.Make(ImageRgba8U(width, height)), self._output,
            prerequisites_of_calc={self.discrete_state_ticket(self._held), self.abstract_state_ticket(self._image)})

    def _sample(self, context: Context, state: State) -> None:
        plant_state = self._plant_state_input.Eval(context)
        state.get_mutable_discrete_state(self._held).set_value(np.r_[1.0, plant_state])
        if self.eager:
            state.get_mutable_abstract_state(self._image).set_value(self._image_input.Eval(context))

    def _output(self, context: Context, output) -> None:
        held = context.get_discrete_state(self._held).value()
        if self.eager:
            output.set_value(context.get_abstract_state(self._image).get_value())
        elif held[0] == 0.0:  # before the first tick
            output.set_value(self._blank)
        else:
            output.set_value(render_state(self.station_ref(), self.sensor, held[1:]))


def render_state(station: Station, sensor: RgbdSensor, plant_state: np.ndarray) -> ImageRgba8U:
    """``sensor``'s colour image of the plant in ``plant_state`` (positions, or positions and
    velocities), rendered in the station's second context."""
    return render_images(station, (sensor,), plant_state)[0]


def render_images(station: Station, sensors: Sequence[RgbdSensor], plant_state: np.ndarray) -> list[ImageRgba8U]:
    """Each of ``sensors``' colour images of ``plant_state``, as :func:`render_state` renders it.
    The state is set once: the cameras then share one update of the geometry's poses."""
    if station.render_context is None:  # its own copy of the render engine and the plant state
        station.render_context = station.diagram.CreateDefaultContext()
    scratch = station.render_context
    plant_context = station.diagram.GetMutableSubsystemContext(station.plant, scratch)
    if len(plant_state) == station.plant.num_positions():
        station.plant.SetPositions(plant_context, plant_state)
    else:
        station.plant.SetPositionsAndVelocities(plant_context, plant_state)
    return [sensor.color_image_output_port().Eval(station.diagram.GetSubsystemContext(sensor, scratch))
            for sensor in sensors]


def set_eager(station: Station, eager: bool) -> None:
    """Render every tick of every RGB hold of ``station`` in its main context (True), or only
    what is read (False, the default)."""
    for hold in station.frame_holds.values():
        hold.eager = eager
