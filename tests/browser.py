"""Headless Chromium screenshots through the DevTools protocol (for pages that never go idle,
such as a live Viser scene or its replay player, where ``--screenshot`` waits forever)."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
import tempfile
import time

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot(
    url: str, path: str, width: int = 960, height: int = 640, wait: float = 6.0, timeout: float = 90.0
) -> bytes:
    """Open `url`, wait `wait` seconds, write a PNG of the viewport to `path` and return it."""
    from websockets.sync.client import connect

    exe = chromium()
    if exe is None:
        raise RuntimeError("chromium is not installed (Debian: apt-get install chromium)")
    profile = tempfile.mkdtemp(prefix="tw-chromium-")
    proc = subprocess.Popen(
        [
            exe,
            *FLAGS,
            f"--window-size={width},{height}",
            "--remote-debugging-port=0",
            f"--user-data-dir={profile}",
            "--enable-unsafe-swiftshader",
            "about:blank",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        ws_url, t0 = None, time.monotonic()
        while ws_url is None:
            line = proc.stderr.readline()
            if not line and proc.poll() is not None:
                raise RuntimeError(f"chromium exited with {proc.returncode} before DevTools started")
            m = re.search(r"DevTools listening on (ws://\S+)", line)
            if m:
                ws_url = m.group(1)
            if time.monotonic() - t0 > timeout:
                raise TimeoutError("chromium: no DevTools endpoint")
        with connect(ws_url, max_size=64 << 20, open_timeout=timeout) as ws:
            counter = iter(range(1, 1 << 30))

            def call(method, params=None, session=None):
                i = next(counter)
                msg = {"id": i, "method": method, "params": params or {}}
                if session:
                    msg["sessionId"] = session
                ws.send(json.dumps(msg))
                while True:
                    r = json.loads(ws.recv(timeout=timeout))
                    if r.get("id") == i:
                        if "error" in r:
                            raise RuntimeError(f"{method}: {r['error']}")
                        return r["result"]

            target = call("Target.createTarget", {"url": url})["targetId"]
            session = call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
            time.sleep(wait)
            png = base64.b64decode(call("Page.captureScreenshot", {"format": "png"}, session)["data"])
        with open(path, "wb") as f:
            f.write(png)
        return png
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)
