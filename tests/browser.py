"""Headless Debian Chromium driven over the DevTools protocol (aiohttp's WebSocket client).

No browser download and no driver: ``.ci/run`` installs Debian's ``chromium``. Used by the
viewer tests and to take the README's screenshot (``python tests/browser.py URL OUT.png``).

A machine with only Python has no Chromium: there the page tests skip, with one line saying
what to install (``chromium_or_skip``). In CI (the ``CI`` environment variable set, as CI
services do) a missing Chromium fails them instead, so the page can never go untested there.
"""

from __future__ import annotations

import asyncio
import base64
import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import aiohttp

MISSING = "chromium not found on PATH: install Debian's chromium (apt-get install chromium)"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--hide-scrollbars", "--remote-debugging-port=0")


def find_chromium() -> str | None:
    """The ``chromium`` on PATH, or None."""
    return shutil.which("chromium")


def in_ci() -> bool:
    """True when the ``CI`` environment variable is set (and not "0" or "false")."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false")


def chromium_or_skip() -> str:
    """Chromium's path; without one, skip the calling test, or in CI (``CI`` set) fail it."""
    import pytest  # only the tests need it; the screenshot script does not

    exe = find_chromium()
    if exe is None:
        if in_ci():
            pytest.fail(f"{MISSING}; CI is set, so the page tests must run", pytrace=False)
        pytest.skip(MISSING)
    return exe


class Browser:
    """One headless Chromium with one page; ``close()`` ends it and removes its profile."""

    def __init__(self, width: int = 1320, height: int = 900, timeout: float = 20.0) -> None:
        exe = find_chromium()
        if exe is None:
            raise RuntimeError(MISSING)
        self._profile = tempfile.TemporaryDirectory(prefix="antnav-chromium-",
                                                    ignore_cleanup_errors=True)
        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self._profile.name}",
             f"--window-size={width},{height}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True)  # its own group: close() ends its helper processes too
        self._ids = itertools.count(1)
        self._loop = asyncio.new_event_loop()
        self._timeout = timeout
        try:
            self._loop.run_until_complete(self._attach(width, height))
        except BaseException:
            self.close()
            raise

    async def _attach(self, width: int, height: int) -> None:
        port_file = Path(self._profile.name) / "DevToolsActivePort"
        deadline = time.monotonic() + self._timeout
        while not (port_file.exists() and port_file.read_text().strip()):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"chromium did not start (exit code {self.proc.poll()})")
            await asyncio.sleep(0.05)
        port = int(port_file.read_text().split()[0])
        self._http = aiohttp.ClientSession()
        async with self._http.get(f"http://127.0.0.1:{port}/json/list") as resp:
            targets = await resp.json(content_type=None)
        page = next(t for t in targets if t.get("type") == "page")
        self._ws = await self._http.ws_connect(page["webSocketDebuggerUrl"], max_msg_size=0)
        await self._call("Emulation.setDeviceMetricsOverride",
                         width=width, height=height, deviceScaleFactor=1, mobile=False)

    async def _call(self, method: str, **params):
        cid = next(self._ids)
        await self._ws.send_str(json.dumps({"id": cid, "method": method, "params": params}))
        async with asyncio.timeout(self._timeout):
            while True:
                msg = json.loads((await self._ws.receive()).data)
                if msg.get("id") == cid:
                    if "error" in msg:
                        raise RuntimeError(f"{method}: {msg['error']}")
                    return msg.get("result", {})

    def call(self, method: str, **params) -> dict:
        return self._loop.run_until_complete(self._call(method, **params))

    def goto(self, url: str) -> None:
        self.call("Page.navigate", url=url)

    def evaluate(self, expression: str):
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def drawn(self) -> dict | None:
        """What the viewer page last drew (``window.antnavDrawn``), or None before a frame."""
        text = self.evaluate("window.antnavDrawn ? JSON.stringify(window.antnavDrawn) : null")
        return json.loads(text) if text else None

    def wait_drawn(self, predicate, timeout: float = 20.0) -> dict:
        deadline = time.monotonic() + timeout
        drawn = None
        while time.monotonic() < deadline:
            drawn = self.drawn()
            if drawn is not None and predicate(drawn):
                return drawn
            time.sleep(0.1)
        raise AssertionError(f"the page never drew what was expected; last: "
                             f"{json.dumps(drawn)[:2000]}")

    def screenshot(self, path: Path) -> Path:
        data = self.call("Page.captureScreenshot", format="png")["data"]
        Path(path).write_bytes(base64.b64decode(data))
        return Path(path)

    def close(self) -> None:
        if getattr(self, "_http", None) is not None:
            self._loop.run_until_complete(self._http.close())
        self._loop.close()
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)  # the group this Popen started
        except ProcessLookupError:
            pass
        self.proc.wait()
        self._profile.cleanup()


if __name__ == "__main__":
    url, out = sys.argv[1], Path(sys.argv[2])
    wait = float(sys.argv[3]) if len(sys.argv) > 3 else 2.0
    b = Browser()
    try:
        b.goto(url)
        time.sleep(wait)
        print(b.screenshot(out))
    finally:
        b.close()
