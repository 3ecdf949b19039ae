"""A headless Chromium driven over the Chrome DevTools Protocol, for tests of the viewer page.

`Browser.open(url)` loads a page and records, until the browser closes, every exception the page's
JavaScript threw, every console error, every log entry and every network request the page made. Every wait
is bounded; a browser that does not answer in time fails the test instead of hanging it.
"""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field

from websockets.sync.client import connect

CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--no-default-browser-check",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-extensions",
    "--disable-default-apps",
    "--disable-dev-shm-usage",
    "--hide-scrollbars",
    "--mute-audio",
    "--password-store=basic",
    "--use-mock-keychain",
    "--remote-debugging-port=0",
    "--remote-allow-origins=*",
)


def chromium_path() -> str | None:
    """The Chromium executable on PATH, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


class BrowserError(RuntimeError):
    """The browser did not start or did not answer in time."""


@dataclass
class PageEvents:
    exceptions: list[str] = field(default_factory=list)
    console_errors: list[str] = field(default_factory=list)
    log_entries: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)  # every request the page began, even if then blocked
    blocked: list[tuple[str, str]] = field(default_factory=list)  # (url, reason) of requests the browser blocked
    _ids: dict[str, str] = field(default_factory=dict)


class Browser:
    """One headless Chromium with one page; use as a context manager."""

    def __init__(self, width: int = 1200, height: int = 900, timeout: float = 20.0):
        exe = chromium_path()
        if exe is None:
            raise BrowserError("no chromium on PATH")
        self.timeout = timeout
        self.events = PageEvents()
        self._profile = tempfile.mkdtemp(prefix="rearrange-chromium-")
        self._proc = subprocess.Popen(
            [
                exe,
                *CHROMIUM_FLAGS,
                f"--user-data-dir={self._profile}",
                f"--window-size={width},{height}",
                "about:blank",
            ],
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self._ws_url = self._await_endpoint()
        self._ws = connect(self._ws_url, max_size=None, open_timeout=timeout, legacy=True)
        self._next_id = 0
        self._pending: dict[int, dict] = {}
        self._load_fired = threading.Event()
        self._lock = threading.Lock()
        target = self._call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self._session = self._call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Network", "Log"):
            self.call(f"{domain}.enable")
        self.call(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
        )

    def _await_endpoint(self) -> str:
        """Read the DevTools websocket address Chromium prints on stderr (bounded by the timeout)."""
        found: list[str] = []
        lines: list[str] = []

        def read() -> None:
            assert self._proc.stderr is not None
            for line in self._proc.stderr:
                lines.append(line)
                m = re.search(r"DevTools listening on (ws://\S+)", line)
                if m and not found:
                    found.append(m.group(1))
            # keep draining so that the browser never blocks on a full pipe

        threading.Thread(target=read, daemon=True).start()
        deadline = time.monotonic() + self.timeout
        while not found and time.monotonic() < deadline and self._proc.poll() is None:
            time.sleep(0.05)
        if not found:
            self.close()
            raise BrowserError("chromium did not start: " + " | ".join(line.strip() for line in lines[-5:]))
        return found[0]

    # --- protocol -----------------------------------------------------------------------------------------
    def _send(self, method: str, params: dict | None, session: str | None) -> int:
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        self._ws.send(json.dumps(message))
        return self._next_id

    def _record(self, message: dict) -> None:
        method, params = message.get("method"), message.get("params", {})
        if method == "Runtime.exceptionThrown":
            d = params["exceptionDetails"]
            self.events.exceptions.append(d.get("exception", {}).get("description") or d.get("text", "?"))
        elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
            self.events.console_errors.append(
                " ".join(str(a.get("value", a.get("description"))) for a in params["args"])
            )
        elif method == "Log.entryAdded":
            entry = params["entry"]
            self.events.log_entries.append(f"{entry.get('level')}: {entry.get('text')}")
        elif method == "Network.requestWillBeSent":
            self.events.requests.append(params["request"]["url"])
            self.events._ids[params["requestId"]] = params["request"]["url"]
        elif method == "Network.loadingFailed" and params.get("blockedReason"):
            self.events.blocked.append((self.events._ids.get(params["requestId"], "?"), params["blockedReason"]))
        elif method == "Page.loadEventFired":
            self._load_fired.set()

    def _receive_until(self, wanted: int) -> dict:
        deadline = time.monotonic() + self.timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError(f"no answer from chromium within {self.timeout} s")
            try:
                message = json.loads(self._ws.recv(timeout=left))
            except TimeoutError:
                raise BrowserError(f"no answer from chromium within {self.timeout} s") from None
            if message.get("id") == wanted:
                if "error" in message:
                    raise BrowserError(f"DevTools error: {message['error']}")
                return message.get("result", {})
            self._record(message)

    def _call(self, method: str, params: dict | None = None) -> dict:
        return self._receive_until(self._send(method, params, None))

    def call(self, method: str, params: dict | None = None) -> dict:
        """A DevTools command on the page; returns its result."""
        return self._receive_until(self._send(method, params, self._session))

    def pump(self, seconds: float) -> None:
        """Read events for `seconds`."""
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                self._record(json.loads(self._ws.recv(timeout=left)))
            except TimeoutError:
                return

    # --- page ----------------------------------------------------------------------------------------------
    def open(self, url: str) -> None:
        """Navigate to `url` and wait for its load event."""
        self._load_fired.clear()
        self.call("Page.navigate", {"url": url})
        deadline = time.monotonic() + self.timeout
        while not self._load_fired.is_set():
            if time.monotonic() > deadline:
                raise BrowserError(f"{url} did not load within {self.timeout} s")
            self.pump(0.05)

    def evaluate(self, expression: str):
        """The JSON value of a JavaScript expression in the page (a thrown error raises BrowserError)."""
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True})
        if "exceptionDetails" in result:
            raise BrowserError(f"evaluating {expression!r}: {result['exceptionDetails'].get('text')}")
        return result["result"].get("value")

    def screenshot(self) -> bytes:
        """A PNG of the viewport."""
        return base64.b64decode(self.call("Page.captureScreenshot", {"format": "png"})["data"])

    def close(self) -> None:
        """Close the connection, end the browser and remove its profile."""
        ws = getattr(self, "_ws", None)
        if ws is not None:
            try:
                ws.close()
            except Exception:
                pass
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait(timeout=5)
        shutil.rmtree(self._profile, ignore_errors=True)

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def file_url(path: str | os.PathLike) -> str:
    """The file:// URL of a local file."""
    from pathlib import Path

    return Path(path).resolve().as_uri()
