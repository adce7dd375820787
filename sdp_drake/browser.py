"""Screenshots of HTML files (e.g. Meshcat recordings) with headless Chromium.

Standard library only, so notebooks, benchmarks and tests can use it without Drake or torch.
A Meshcat recording (``Meshcat.StaticHtml()``) is self-contained: it loads without a network
and plays its animation on load. Chromium's ``--virtual-time-budget`` lets the page's clock
(timers, ``requestAnimationFrame``, so the animation) run that many milliseconds of virtual
time before the screenshot, as fast as the machine allows, so a screenshot shows the animation
at a chosen moment instead of whenever a real-time wait happened to end.

WebGL is drawn in software (SwiftShader through ANGLE), so no GPU or display is needed.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

# Names a Chromium binary goes by: Debian's package first (`apt-get install chromium`).
CHROMIUM_NAMES: tuple[str, ...] = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

# Flags for a headless screenshot on a machine with no GPU, no display and no network:
# software WebGL (SwiftShader through ANGLE; ``--enable-unsafe-swiftshader`` keeps newer
# Chromiums from refusing it), no sandbox (containers often run as root, where Chromium
# refuses to start sandboxed), nothing fetched in the background, no first-run dialogs
# and no scrollbars over the page.
HEADLESS_FLAGS: tuple[str, ...] = (
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-extensions",
    "--no-first-run",
    "--no-default-browser-check",
    "--hide-scrollbars",
    "--mute-audio",
)


def find_chromium() -> str | None:
    """The path of a Chromium (or Chrome) binary on ``PATH``, or None when there is none."""
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path is not None:
            return path
    return None


def screenshot_html(html: Path, png: Path, *, width: int = 800, height: int = 600,
                    virtual_time_ms: int = 5000, timeout_s: float = 60.0,
                    user_data_dir: Path | None = None, chromium: str | None = None) -> None:
    """Open ``html`` in headless Chromium and write a ``width`` x ``height`` PNG screenshot.

    The screenshot is taken after ``virtual_time_ms`` milliseconds of the page's virtual time
    (must be > 0: Chromium waits forever on a zero budget). ``user_data_dir`` is Chromium's
    profile folder (default: a fresh temporary one, removed afterwards), so runs never share
    state; ``chromium`` the binary (default: :func:`find_chromium`).

    Raises FileNotFoundError when no Chromium is found or ``html`` does not exist, and
    RuntimeError when Chromium fails, runs past ``timeout_s`` (its whole process group is
    then killed) or writes no PNG; the message carries the end of Chromium's output.
    """
    html, png = Path(html).resolve(), Path(png).resolve()
    if not html.is_file():
        raise FileNotFoundError(f"no HTML file at {html}")
    if virtual_time_ms <= 0:
        raise ValueError(f"virtual_time_ms must be > 0, not {virtual_time_ms}")
    binary = chromium or find_chromium()
    if binary is None:
        raise FileNotFoundError(f"no Chromium on PATH (looked for {', '.join(CHROMIUM_NAMES)}); "
                                f"on Debian: `apt-get install chromium`, or `bash scripts/install.sh --test`")
    png.parent.mkdir(parents=True, exist_ok=True)
    png.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="sdp-chromium-") as tmp:
        profile = Path(user_data_dir) if user_data_dir is not None else Path(tmp)
        profile.mkdir(parents=True, exist_ok=True)
        cmd = [binary, *HEADLESS_FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}",
               f"--virtual-time-budget={int(virtual_time_ms)}", f"--screenshot={png}", html.as_uri()]
        # A session of its own, so a timeout kills the renderer and GPU processes too.
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                errors="replace", start_new_session=True)
        try:
            output, _ = proc.communicate(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            output, _ = proc.communicate()
            raise RuntimeError(f"chromium ran past {timeout_s:g} s on {html}:\n{_tail(output)}") from None
    if proc.returncode != 0:
        raise RuntimeError(f"chromium exited with {proc.returncode} on {html}:\n{_tail(output)}")
    if not png.is_file() or png.stat().st_size == 0:
        raise RuntimeError(f"chromium wrote no screenshot of {html}:\n{_tail(output)}")


def _tail(text: str, lines: int = 20) -> str:
    """The last lines of Chromium's output, without its repeated WebGL performance notes."""
    kept = [line for line in text.splitlines() if "GL Driver Message" not in line]
    return "\n".join(kept[-lines:])
