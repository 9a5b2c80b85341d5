"""A screenshot of a web page taken by headless Chromium once the page says it is ready.

    python -m train.page_screenshot --url http://localhost:8765/ --out view.png \\
        --ready "window.aerlocView && window.aerlocView.particles > 0"

`chromium --headless --screenshot` captures right after the load event, before a page that
streams its content (the live view's Server-Sent Events) has drawn anything, and its virtual
time never ends while a stream is open. This drives Chromium through the DevTools protocol over
a pipe instead (--remote-debugging-pipe: NUL-terminated JSON on file descriptors 3 and 4, no
WebSocket library needed): open the page, evaluate the ``ready`` expression until it is true,
capture. The browser is $AERLOC_CHROMIUM, else the first of chromium, chromium-browser,
google-chrome on the PATH (Debian: apt-get install chromium).
"""
from __future__ import annotations

import argparse
import base64
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from PIL import Image

from ..core.atomic import atomic_path

BROWSERS = ("chromium", "chromium-browser", "google-chrome")


def find_browser() -> str:
    """The Chromium executable; FileNotFoundError (one line) when there is none."""
    named = os.environ.get("AERLOC_CHROMIUM")
    if named:
        if shutil.which(named) is None:
            raise FileNotFoundError(f"AERLOC_CHROMIUM={named}: not an executable")
        return named
    for name in BROWSERS:
        if shutil.which(name):
            return name
    raise FileNotFoundError("no headless browser: install chromium (apt-get install chromium) or set AERLOC_CHROMIUM")


class DevTools:
    """Chromium with its DevTools protocol on a pipe; commands go to one page (a flat session)."""

    def __init__(self, width: int, height: int):
        self.profile = tempfile.TemporaryDirectory(prefix="aerloc-chromium-")
        commands_read, self._commands = os.pipe()   # we write, Chromium reads on fd 3
        self._replies, replies_write = os.pipe()    # Chromium writes on fd 4, we read
        command = [find_browser(), "--headless", "--disable-gpu", "--hide-scrollbars", "--no-first-run",
                   "--no-default-browser-check", "--mute-audio", f"--user-data-dir={self.profile.name}",
                   f"--window-size={width},{height}", "--remote-debugging-pipe"]
        if os.geteuid() == 0:
            command.append("--no-sandbox")  # Chromium refuses to run its sandbox as root (CI containers)

        def descriptors():
            # Through fresh copies, so that neither end is overwritten by the other's dup2; 3 and
            # 4 are kept open by pass_fds (subprocess closes the others after this function).
            commands, replies = os.dup(commands_read), os.dup(replies_write)
            os.dup2(commands, 3)
            os.dup2(replies, 4)

        self.process = subprocess.Popen(command, pass_fds=(3, 4), preexec_fn=descriptors,
                                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(commands_read)
        os.close(replies_write)
        self._buffer = b""
        self._next_id = 0
        self.session = None
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height, deviceScaleFactor=1, mobile=False)

    def call(self, method: str, **params) -> dict:
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params}
        if self.session is not None and not method.startswith(("Target.", "Browser.")):
            message["sessionId"] = self.session
        os.write(self._commands, json.dumps(message).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise RuntimeError(f"Chromium: {method}: {reply['error'].get('message', reply['error'])}")
                return reply.get("result", {})

    def _read(self) -> dict:
        while b"\0" not in self._buffer:
            chunk = os.read(self._replies, 1 << 20)
            if not chunk:
                raise RuntimeError(f"Chromium exited (status {self.process.poll()})")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def evaluate(self, expression: str):
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"page: {result['exceptionDetails'].get('text', 'exception')} in {expression!r}")
        return result["result"].get("value")

    def close(self) -> None:
        try:
            self.call("Browser.close")
        except (RuntimeError, OSError):
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        for descriptor in (self._commands, self._replies):
            os.close(descriptor)
        self.profile.cleanup()


def screenshot(url: str, ready: str, width: int = 1200, height: int = 800, timeout_s: float = 60.0) -> bytes:
    """PNG bytes of ``url`` at ``width``×``height`` CSS pixels once the JavaScript expression
    ``ready`` is true (TimeoutError after ``timeout_s``)."""
    browser = DevTools(width, height)
    try:
        browser.call("Page.enable")
        browser.call("Page.navigate", url=url)
        deadline = time.monotonic() + timeout_s
        while not browser.evaluate(f"Boolean({ready})"):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url}: not ready after {timeout_s:g} s ({ready})")
            time.sleep(0.1)
        # Two animation frames: what the page drew in the frame that made it ready is on screen.
        browser.evaluate("new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)))")
        return base64.b64decode(browser.call("Page.captureScreenshot", format="png")["data"])
    finally:
        browser.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", required=True)
    parser.add_argument("--out", required=True, type=Path, help="PNG file")
    parser.add_argument("--ready", default="document.readyState === 'complete'",
                        help="JavaScript expression: capture once it is true")
    parser.add_argument("--width", type=int, default=1200)
    parser.add_argument("--height", type=int, default=800)
    parser.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for --ready")
    parser.add_argument("--colours", type=int, default=0,
                        help="save a palette PNG of at most this many colours (2-256; 0: full colour)")
    args = parser.parse_args(argv)
    try:
        if args.width < 16 or args.height < 16:
            raise ValueError("--width and --height must be at least 16")
        if args.colours and not 2 <= args.colours <= 256:
            raise ValueError(f"--colours must be 0 or 2-256, not {args.colours}")
        png = screenshot(args.url, args.ready, args.width, args.height, args.timeout)
        with atomic_path(args.out) as tmp:
            if args.colours:
                # Octree quantisation without dithering keeps small runs of exact colour (a
                # particle, a marker) exact, and a map screenshot becomes a sixth of its size.
                image = Image.open(io.BytesIO(png)).convert("RGB")
                image.quantize(colors=args.colours, method=Image.Quantize.FASTOCTREE,
                               dither=Image.Dither.NONE).save(tmp, format="PNG", optimize=True)
            else:
                tmp.write_bytes(png)
    except (OSError, RuntimeError, ValueError) as error:
        print(f"train.page_screenshot: {error}", file=sys.stderr)
        return 1
    print(f"train.page_screenshot: {args.out} ({args.out.stat().st_size} bytes)")
    return 0
