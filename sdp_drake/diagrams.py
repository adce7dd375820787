"""Drawing Drake diagrams: Graphviz SVG from a diagram's ``GetGraphvizString``.

Needs Graphviz's ``dot`` program on the PATH (Debian/Ubuntu: ``apt-get install graphviz``;
conda: ``conda install graphviz``). Imports no Drake itself: anything with Drake's
``GetGraphvizString(max_depth=...)`` method (a ``Diagram`` or any ``System``) can be drawn.

    from IPython.display import SVG
    SVG(diagram_svg(station.diagram))
"""

from __future__ import annotations

import shutil
import subprocess
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # only for the annotations
    from pydrake.systems.framework import System


class GraphvizNotFoundError(RuntimeError):
    """Graphviz's ``dot`` program is not installed (or not on the PATH)."""


def dot_to_svg(source: str, *, dot: str = "dot", timeout: float = 60.0) -> str:
    """Render Graphviz ``source`` (the dot language) to an SVG document with the ``dot`` program.

    Raises :class:`GraphvizNotFoundError` when ``dot`` cannot be found, and ``RuntimeError``
    with Graphviz's message when it rejects the source.
    """
    executable = shutil.which(dot)
    if executable is None:
        raise GraphvizNotFoundError(
            f"Graphviz's {dot!r} program was not found on the PATH; install Graphviz "
            "(apt-get install graphviz, or conda install graphviz) to draw diagrams")
    result = subprocess.run([executable, "-Tsvg"], input=source, capture_output=True, text=True,
                            timeout=timeout, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"{dot} -Tsvg failed ({result.returncode}): {result.stderr.strip()}")
    return result.stdout


def diagram_svg(diagram: System, max_depth: int = 1, *, dot: str = "dot") -> str:
    """The SVG drawing of a Drake diagram (or any system), as a string.

    ``max_depth`` is the number of levels of nested diagrams drawn open (0: the diagram as one
    box with its exported ports; 1: its subsystems and their connections).
    """
    return dot_to_svg(diagram.GetGraphvizString(max_depth=max_depth), dot=dot)
