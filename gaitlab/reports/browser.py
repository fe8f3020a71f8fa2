"""Render a report in headless Chromium and take a screenshot (to check that the page shows every plot).

Used by ``benchmarks/report_screenshot.py`` and the test suite; needs a ``chromium`` (or
``chromium-browser`` / ``google-chrome``) executable, e.g. Debian's ``apt-get install chromium``.
The browser runs offline: no sandbox, no GPU, no network services, a throw-away profile.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

CANDIDATES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def find_chromium() -> str | None:
    """Path of a Chromium-like browser, or None."""
    for name in CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot(html: str | Path, png: str | Path, width: int = 1200, height: int = 8000, timeout: float = 120.0,
               browser: str | None = None) -> Path:
    """Open ``html`` (a file) in headless Chromium and write a ``width`` x ``height`` PNG screenshot.

    Raises FileNotFoundError when no browser is installed and RuntimeError when it fails.
    """
    browser = browser or find_chromium()
    if browser is None:
        raise FileNotFoundError("no chromium executable found (apt-get install chromium)")
    html, png = Path(html).resolve(), Path(png).resolve()
    png.parent.mkdir(parents=True, exist_ok=True)
    if png.exists():
        png.unlink()
    with tempfile.TemporaryDirectory(prefix="gaitlab-chromium-") as profile:
        cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--hide-scrollbars", f"--user-data-dir={profile}", f"--screenshot={png}",
               f"--window-size={width},{height}", html.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if not png.is_file():
        raise RuntimeError(f"chromium wrote no screenshot (exit {proc.returncode}): {proc.stderr.strip()[-800:]}")
    return png
