"""Which render engine the cameras use: VTK (the default) or OpenGL, one kind per process.

``RenderEngineGl`` renders a frame in about two thirds of VTK's time here (docs/results.md), but
it needs an X display (drake#21050), and a process that builds both kinds fails with an X error.
So the choice is the process's: ``--renderer gl`` on a command sets ``SDP_DRAKE_RENDERER``, which
the worker processes it spawns inherit, and starts Xvfb where there is no display. Frames differ
between the engines by about 1 of 255 at object outlines: a policy is evaluated on the engine
its training frames were rendered with (the shipped checkpoints: VTK).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess

from pydrake.geometry import MakeRenderEngineGl, MakeRenderEngineVtk, RenderEngineGlParams, RenderEngineVtkParams

from sdp_drake.errors import CliError

ENV = "SDP_DRAKE_RENDERER"
RENDERERS: tuple[str, ...] = ("vtk", "gl")


class RendererError(RuntimeError):
    """The render engine asked for cannot run here; the message says what to install or use."""


def current_renderer() -> str:
    """This process's render engine kind (``SDP_DRAKE_RENDERER``, default ``vtk``)."""
    kind = os.environ.get(ENV, "vtk")
    if kind not in RENDERERS:
        raise RendererError(f"{ENV}={kind!r}: choose one of {', '.join(RENDERERS)}")
    return kind


def make_render_engine(lights: list) -> object:
    """A render engine of this process's kind with ``lights`` (empty: Drake's default headlight)."""

    if current_renderer() == "gl":
        ensure_display()
        return MakeRenderEngineGl(RenderEngineGlParams(lights=lights) if lights else RenderEngineGlParams())
    return MakeRenderEngineVtk(RenderEngineVtkParams(lights=lights) if lights else RenderEngineVtkParams())


def ensure_display() -> None:
    """An X display for RenderEngineGl: ``DISPLAY`` as it is, or a private Xvfb started now
    (stopped after this process exits); RendererError when there is neither."""
    if os.environ.get("DISPLAY"):
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        raise RendererError("--renderer gl needs an X display and none is set: install Xvfb "
                            "(apt-get install xvfb, as scripts/install.sh does) or use --renderer vtk")
    read, write = os.pipe()
    # A watcher stops the server once this process is gone: stopping it at exit from here would
    # come before the GL engine's own clean-up (an X error), and this process's worker processes
    # connect and disconnect while it lives, so the server cannot end with its last client.
    watch = (f'"$0" -displayfd {write} -screen 0 64x64x24 -nolisten tcp & x=$!; '
             f"while kill -0 {os.getpid()} 2>/dev/null; do sleep 1; done; kill $x")
    server = subprocess.Popen(["sh", "-c", watch, xvfb], pass_fds=(write,), stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)
    os.close(write)
    with os.fdopen(read) as fh:
        number = fh.readline().strip()  # Xvfb writes its display number once it accepts clients
    if not number:
        server.kill()
        raise RendererError("Xvfb did not start; use --renderer vtk")
    os.environ["DISPLAY"] = f":{number}"


def add_renderer_argument(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    parser.add_argument("--renderer", choices=RENDERERS, default=None,
                        help=f"vtk (default) or gl (faster, Xvfb); also ${ENV}")


def apply_renderer(args: argparse.Namespace) -> None:
    """Make ``--renderer`` this process's and its workers' choice; one line if it cannot run."""

    if getattr(args, "renderer", None):
        os.environ[ENV] = args.renderer
    try:
        if current_renderer() == "gl":
            ensure_display()
    except RendererError as exc:
        raise CliError(str(exc)) from None
