"""Headless Chromium driven over the Chrome DevTools Protocol, to check and time the
design-review page (tests, `larynx-sim bench --only report`).

Debian's `chromium` is started with a fresh profile, no network services and software
WebGL (SwiftShader, so plotly's 3D view draws without a GPU); one websocket to its page
target sends commands and collects console errors and uncaught exceptions. A direct
DevTools client needs only `websockets` (no browser download, no driver binary).
"""

from __future__ import annotations

from contextlib import ExitStack
from dataclasses import dataclass, field
import json
import os
from pathlib import Path
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request

from larynx_sim.models.errors import InternalError, ParameterError

FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--hide-scrollbars",
         "--remote-debugging-port=0", "--remote-allow-origins=*")
START_TIMEOUT_S = 30.0
_ERROR_EVENTS = ("Runtime.exceptionThrown", "Runtime.consoleAPICalled", "Log.entryAdded")
# Until every plotly div is drawn and two animation frames have passed (WebGL painted)
_READY = """new Promise(done => {
  const start = performance.now();
  const poll = () => {
    const all = document.querySelectorAll('.plotly-graph-div').length;
    const drawn = document.querySelectorAll('.plotly-graph-div .main-svg').length > 0 &&
      Array.from(document.querySelectorAll('.plotly-graph-div')).every(d => d._fullLayout);
    if ((all === 0 || drawn) || performance.now() - start > 20000) {
      requestAnimationFrame(() => requestAnimationFrame(() => done(all)));
    } else { setTimeout(poll, 10); }
  };
  poll();
})"""


def find_chromium() -> str | None:
    """The Chromium executable (LARYNX_SIM_CHROMIUM, else `chromium` on PATH), or None."""
    named = os.environ.get("LARYNX_SIM_CHROMIUM")
    if named:
        return named if Path(named).is_file() else None
    return shutil.which("chromium") or shutil.which("chromium-browser")


@dataclass
class PageLoad:
    """One opening of a page: seconds from navigation to every figure drawn, and the
    console errors and uncaught exceptions seen meanwhile."""

    seconds: float
    errors: list[str] = field(default_factory=list)


def _error_text(message: dict) -> str | None:
    """The text of an error event, None for an event that is no error."""
    method, params = message.get("method"), message.get("params", {})
    if method == "Runtime.exceptionThrown":
        details = params.get("exceptionDetails", {})
        return "exception: " + str(details.get("exception", {}).get("description") or details.get("text"))
    if method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
        return "console.error: " + " ".join(str(a.get("value", a.get("description", ""))) for a in params["args"])
    if method == "Log.entryAdded" and params.get("entry", {}).get("level") == "error":
        return "log: " + params["entry"].get("text", "")
    return None


class HeadlessChromium:
    """A headless Chromium with one page; a context manager that ends the browser."""

    def __init__(self, executable: str | None = None, width: int = 1280, height: int = 1000):
        if not (0 < width <= 8192 and 0 < height <= 8192):
            raise ParameterError(f"window {width}x{height} is not allowed: each side must be in [1, 8192]")
        self.executable = executable or find_chromium()
        if self.executable is None:
            raise InternalError("no Chromium found: install Debian's `chromium` (or set LARYNX_SIM_CHROMIUM)")
        self.width, self.height = width, height
        self._profile = tempfile.TemporaryDirectory(prefix="larynx-sim-chromium-", ignore_cleanup_errors=True)
        self._exit = ExitStack()
        self._process = None
        self._socket = None
        self._next_id = 0
        self.events: list[dict] = []

    def __enter__(self) -> HeadlessChromium:
        try:
            return self._start()
        except BaseException:  # a failed start ends the browser and its profile too
            self.__exit__(None, None, None)
            raise

    def _start(self) -> HeadlessChromium:
        from websockets.sync.client import connect

        profile = Path(self._profile.name)
        # Its own process group: renderer and GPU processes end with it (os.killpg in __exit__).
        self._process = subprocess.Popen([self.executable, *FLAGS, f"--user-data-dir={profile}",
                                          f"--window-size={self.width},{self.height}", "about:blank"],
                                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                         stderr=subprocess.DEVNULL, start_new_session=True)
        port = self._wait_for_port(profile / "DevToolsActivePort")
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=5) as response:
                pages = [t for t in json.load(response) if t.get("type") == "page"]
            if pages or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        if not pages:
            raise InternalError("Chromium started without a page to drive")
        self._socket = self._exit.enter_context(connect(pages[0]["webSocketDebuggerUrl"], max_size=None,
                                                        open_timeout=START_TIMEOUT_S))
        for domain in ("Page", "Runtime", "Log"):
            self.call(f"{domain}.enable")
        return self

    def _wait_for_port(self, path: Path) -> int:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            if self._process.poll() is not None:
                raise InternalError(f"Chromium ({self.executable}) exited with code {self._process.returncode} "
                                    f"at start")
            try:
                return int(path.read_text(encoding="utf-8").split()[0])
            except (OSError, IndexError, ValueError):
                time.sleep(0.05)
        raise InternalError(f"Chromium gave no DevTools port within {START_TIMEOUT_S:g} s")

    def __exit__(self, *exc) -> None:
        if self._socket is not None:
            try:
                self.call("Browser.close", timeout=10)  # ends the renderer and GPU processes too
            except Exception:  # the browser is gone already (or hangs): it is ended below
                pass
        self._exit.close()
        if self._process is not None:
            try:  # closed over DevTools, it ends by itself; a failed start is ended at once
                self._process.wait(timeout=10 if self._socket is not None else 0)
            except subprocess.TimeoutExpired:
                pass
            try:  # the whole group: no renderer or GPU process outlives the browser
                os.killpg(self._process.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            self._process.wait()
        self._profile.cleanup()

    def _receive(self, timeout: float) -> dict:
        message = json.loads(self._socket.recv(timeout=timeout))
        if "method" in message:
            self.events.append(message)
        return message

    def call(self, method: str, timeout: float = 60.0, **params) -> dict:
        """Send one DevTools command and return its result (events are kept)."""
        self._next_id += 1
        self._socket.send(json.dumps({"id": self._next_id, "method": method, "params": params}))
        while True:
            message = self._receive(timeout)
            if message.get("id") == self._next_id:
                if "error" in message:
                    raise InternalError(f"Chromium refused {method}: {message['error']}")
                return message.get("result", {})

    def evaluate(self, expression: str, timeout: float = 60.0):
        """The value of a JavaScript expression in the page (promises awaited)."""
        result = self.call("Runtime.evaluate", timeout=timeout, expression=expression, returnByValue=True,
                           awaitPromise=True)
        if "exceptionDetails" in result:
            raise InternalError(f"the page's JavaScript failed: {result['exceptionDetails'].get('text')}")
        return result["result"].get("value")

    def errors(self) -> list[str]:
        """Console errors and uncaught exceptions seen so far."""
        return [text for text in map(_error_text, self.events) if text]

    def open(self, path: str | os.PathLike, timeout: float = 60.0) -> PageLoad:
        """Open a file and wait until its figures are drawn; how long that took."""
        self.events.clear()
        start = time.perf_counter()
        self.call("Page.navigate", url=Path(path).resolve().as_uri())
        while not any(e.get("method") == "Page.loadEventFired" for e in self.events):
            self._receive(timeout)
        self.evaluate(_READY, timeout)
        return PageLoad(time.perf_counter() - start, self.errors())

    def screenshot(self, selector: str | None = None) -> bytes:
        """A PNG of the viewport, or of the element matched by `selector`."""
        params = {"format": "png"}
        if selector:
            box = self.evaluate(f"(() => {{ const e = document.querySelector({json.dumps(selector)}); "
                                f"e.scrollIntoView(); const r = e.getBoundingClientRect(); "
                                f"return [r.x + scrollX, r.y + scrollY, r.width, r.height]; }})()")
            params["clip"] = {"x": box[0], "y": box[1], "width": box[2], "height": box[3], "scale": 1}
            params["captureBeyondViewport"] = True
        import base64

        return base64.b64decode(self.call("Page.captureScreenshot", **params)["data"])
