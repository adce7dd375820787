"""Screenshots of HTML files (e.g. Meshcat recordings) with headless Chromium, and JavaScript
evaluated in a page as it runs (e.g. a page playing a video).

Standard library only, so notebooks, benchmarks and tests can use it without Drake or torch.
Chromium is driven over its DevTools pipe, in real time: a page is opened, a script puts it in
the state to show (a Meshcat recording (``Meshcat.StaticHtml()``, self-contained, no network)
paused at a chosen time of its animation), and the screenshot is taken after it has drawn, so
the picture does not depend on how fast the machine is. (``--virtual-time-budget`` screenshots
were tried first: on a loaded 2-core machine Chromium sometimes never returned, twice in a row.)

WebGL is drawn in software (SwiftShader through ANGLE), so no GPU or display is needed.
"""

from __future__ import annotations

import base64
import contextlib
import fcntl
import json
import os
import re
import select
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any


def meshcat_payload(html: str | Path) -> bytes:
    """The commands a Meshcat static HTML file (``Meshcat.StaticHtml()``) replays, joined: it
    embeds the scene and its animation as base64 msgpack blobs, which name the objects and the
    ``animation`` they carry."""
    text = Path(html).read_text()
    if not text.lstrip().startswith("<"):
        raise ValueError(f"{html} is not an HTML file")
    return b"".join(base64.b64decode(b) for b in re.findall(r"base64,([A-Za-z0-9+/=]+)", text))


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


def screenshot_page(html: Path, shots: Mapping[Path, str], *, ready: str, width: int = 800,
                    height: int = 600, timeout_s: float = 60.0, user_data_dir: Path | None = None,
                    chromium: str | None = None) -> None:
    """Open ``html`` in headless Chromium, in real time, wait until the JavaScript ``ready`` is
    truthy, then for each ``png -> script`` of ``shots`` in order: run ``script`` (awaited when
    it gives a promise), let the page draw two frames and write a ``width`` x ``height`` PNG.

    The scripts put the page in the state to show (e.g. :func:`meshcat_seek` stops a Meshcat
    recording at a chosen time), so what is drawn does not depend on how fast the machine is.
    ``user_data_dir`` is Chromium's profile folder (default: a fresh temporary one); ``chromium``
    the binary (default: :func:`find_chromium`).

    Raises FileNotFoundError when no Chromium is found or ``html`` does not exist, TimeoutError
    when ``ready`` is still falsy or a step has not finished after ``timeout_s`` in all, and
    RuntimeError when a script throws or Chromium fails (with the end of its output).
    """
    html = Path(html).resolve()
    if not html.is_file():
        raise FileNotFoundError(f"no HTML file at {html}")
    with _devtools(html, _chromium_binary(chromium), user_data_dir, time.monotonic() + timeout_s,
                   (f"--window-size={width},{height}",)) as devtools:
        session = _page_session(devtools)
        devtools.call("Emulation.setDeviceMetricsOverride", session, width=width, height=height,
                      deviceScaleFactor=1, mobile=False)
        _wait_truthy(devtools, session, ready, 0.2, html)
        for png, script in shots.items():
            _evaluate(devtools, session, f"(async () => {{ await ({script}); {_TWO_FRAMES} }})()")
            data = devtools.call("Page.captureScreenshot", session, format="png")["data"]
            png = Path(png)
            png.parent.mkdir(parents=True, exist_ok=True)
            png.write_bytes(base64.b64decode(data))


# Two animation frames: whatever the last script changed has been drawn.
_TWO_FRAMES = "for (let i = 0; i < 2; i++) await new Promise(r => requestAnimationFrame(r));"

# A Meshcat recording (``Meshcat.StaticHtml()``) is ready once its animation is loaded: the
# animation is the second-last of its commands, the camera target the last, one frame later.
MESHCAT_READY = ("typeof viewer !== 'undefined' && viewer.animator.duration > 0 && "
                 "document.readyState === 'complete'")


def meshcat_seek(seconds: float | None) -> str:
    """A script for :func:`screenshot_page`: the Meshcat recording paused at ``seconds`` of its
    animation (None: at its end), and two frames drawn so the last camera command has landed."""
    at = "viewer.animator.duration" if seconds is None else f"{float(seconds)!r}"
    return (f"(async () => {{ {_TWO_FRAMES} viewer.animator.pause(); viewer.animator.seek({at}); "
            f"viewer.set_dirty(); }})()")


def evaluate_until(html: Path, expression: str, *, timeout_s: float = 60.0, poll_s: float = 0.2,
                   user_data_dir: Path | None = None, chromium: str | None = None) -> Any:
    """Open ``html`` in headless Chromium, in real time, and evaluate the JavaScript
    ``expression`` in the page every ``poll_s`` seconds until its value is truthy; return that
    value (as JSON gives it). For what needs real time, e.g. a ``<video>`` playing: media
    decoding does not wait for virtual time, so on a busy machine a virtual-time budget can
    run out before a video has started.

    Raises TimeoutError carrying the last value when it is still falsy after ``timeout_s``;
    other arguments and errors as :func:`screenshot_html`.
    """
    html = Path(html).resolve()
    if not html.is_file():
        raise FileNotFoundError(f"no HTML file at {html}")
    with _devtools(html, _chromium_binary(chromium), user_data_dir, time.monotonic() + timeout_s) as devtools:
        return _wait_truthy(devtools, _page_session(devtools), expression, poll_s, html)


def _page_session(devtools: _DevTools) -> str:
    """A DevTools session on the tab opened on the command line (it appears shortly after start)."""
    while True:
        page = next((t["targetId"] for t in devtools.call("Target.getTargets")["targetInfos"]
                     if t["type"] == "page"), None)
        if page is not None:
            return devtools.call("Target.attachToTarget", targetId=page, flatten=True)["sessionId"]
        time.sleep(0.05)


def _wait_truthy(devtools: _DevTools, session: str, expression: str, poll_s: float, html: Path) -> Any:
    """The value of ``expression`` once it is truthy, polled every ``poll_s`` seconds."""
    while True:
        reply = devtools.call("Runtime.evaluate", session, expression=expression, returnByValue=True)
        value = reply["result"].get("value")  # an exception (e.g. the page still loading): no value
        if value:
            return value
        if time.monotonic() + poll_s > devtools.deadline:
            raise TimeoutError(f"{expression!r} still {value!r} on {html}")
        time.sleep(poll_s)


def _evaluate(devtools: _DevTools, session: str, expression: str) -> Any:
    """The value of ``expression``, its promise awaited; RuntimeError when it throws."""
    reply = devtools.call("Runtime.evaluate", session, expression=expression, returnByValue=True,
                          awaitPromise=True)
    if "exceptionDetails" in reply:
        raise RuntimeError(f"{expression!r} threw: {reply['exceptionDetails'].get('exception', {}).get('description')}")
    return reply["result"].get("value")


class _DevTools:
    """Calls over Chromium's DevTools pipe (``--remote-debugging-pipe``: commands into its fd 3,
    replies out of its fd 4, NUL-terminated JSON): one command out, events skipped until its
    reply, every read bounded by ``deadline`` (``time.monotonic()``)."""

    def __init__(self, write_fd: int, read_fd: int, deadline: float) -> None:
        self.write_fd, self.read_fd, self.deadline = write_fd, read_fd, deadline
        self._buffer = b""
        self._last_id = 0

    def call(self, method: str, session: str | None = None, **params: Any) -> dict[str, Any]:
        self._last_id += 1
        message: dict[str, Any] = {"id": self._last_id, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        os.write(self.write_fd, json.dumps(message).encode() + b"\0")
        while True:
            while b"\0" not in self._buffer:
                left = self.deadline - time.monotonic()
                if left <= 0 or not select.select([self.read_fd], [], [], left)[0]:
                    raise TimeoutError(f"no DevTools reply to {method} in time")
                chunk = os.read(self.read_fd, 1 << 16)
                if not chunk:
                    raise RuntimeError(f"chromium closed its DevTools pipe during {method}")
                self._buffer += chunk
            raw, self._buffer = self._buffer.split(b"\0", 1)
            reply = json.loads(raw)
            if reply.get("id") == self._last_id:
                if "error" in reply:
                    raise RuntimeError(f"DevTools {method}: {reply['error']}")
                return reply["result"]


@contextlib.contextmanager
def _devtools(html: Path, binary: str, user_data_dir: Path | None, deadline: float,
              flags: tuple[str, ...] = ()) -> Iterator[_DevTools]:
    """Headless Chromium on ``html`` with its DevTools pipe open; closed and ended on exit (a
    RuntimeError raised inside carries the end of Chromium's output)."""
    # The child's ends first go to fds >= 10, so that moving them to 3 and 4 overwrites neither
    # (bash, not dash: dash takes one-digit fds only).
    pipes = [os.pipe(), os.pipe()]
    (cmd_r, cmd_w), (out_r, out_w) = ([fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10) for fd in p] for p in pipes)
    for fd in (fd for p in pipes for fd in p):
        os.close(fd)
    move = f'exec 3<&{cmd_r} 4>&{out_w} {cmd_r}<&- {out_w}>&-; exec "$0" "$@"'
    with tempfile.TemporaryDirectory(prefix="sdp-chromium-") as tmp, open(Path(tmp) / "log", "w+") as log:
        profile = Path(user_data_dir) if user_data_dir is not None else Path(tmp) / "profile"
        profile.mkdir(parents=True, exist_ok=True)
        # A session of its own, so that a kill reaches the renderer and GPU processes too.
        proc = subprocess.Popen(["bash", "-c", move, binary, *HEADLESS_FLAGS, f"--user-data-dir={profile}",
                                 *flags, "--remote-debugging-pipe", html.as_uri()],
                                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                pass_fds=(cmd_r, out_w), start_new_session=True)
        os.close(cmd_r)
        os.close(out_w)
        try:
            yield _DevTools(cmd_w, out_r, deadline)
        except RuntimeError as exc:
            log.seek(0)
            raise RuntimeError(f"{exc} on {html}:\n{_tail(log.read())}") from None
        finally:
            os.close(cmd_w)  # Chromium quits when its pipe closes
            os.close(out_r)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def _chromium_binary(chromium: str | None) -> str:
    """``chromium``, or the one :func:`find_chromium` finds; FileNotFoundError when none."""
    binary = chromium or find_chromium()
    if binary is None:
        raise FileNotFoundError(f"no Chromium on PATH (looked for {', '.join(CHROMIUM_NAMES)}); "
                                f"on Debian: `apt-get install chromium`, or `bash scripts/install.sh --test`")
    return binary


def _tail(text: str, lines: int = 20) -> str:
    """The last lines of Chromium's output, without its repeated WebGL performance notes."""
    kept = [line for line in text.splitlines() if "GL Driver Message" not in line]
    return "\n".join(kept[-lines:])
