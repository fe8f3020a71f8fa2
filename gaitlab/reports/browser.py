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


#: Appended to a copy of the page: once loaded (and the videos have their first frame, or failed), write
#: every image's and video's state into an attribute of <body>, which --dump-dom prints.
_MEDIA_PROBE = """<script>
(function () {
  function done() {
    var imgs = Array.prototype.map.call(document.images, function (i) {
      return {src: i.src.slice(0, 40), complete: i.complete, width: i.naturalWidth, height: i.naturalHeight};
    });
    var vids = Array.prototype.map.call(document.querySelectorAll('video'), function (v) {
      return {readyState: v.readyState, width: v.videoWidth, height: v.videoHeight, duration: v.duration,
              error: v.error ? v.error.code : 0};
    });
    document.body.setAttribute('data-gaitlab-media', JSON.stringify({images: imgs, videos: vids}));
  }
  window.addEventListener('load', function () {
    var vids = Array.prototype.slice.call(document.querySelectorAll('video'));
    var left = vids.length;
    if (!left) { done(); return; }
    vids.forEach(function (v) {
      if (v.readyState >= 2) { if (--left === 0) done(); return; }
      var once = function () { v.removeEventListener('loadeddata', once); v.removeEventListener('error', once, true);
                               if (--left === 0) done(); };
      v.addEventListener('loadeddata', once);
      v.addEventListener('error', once, true);
    });
    setTimeout(done, 8000);
  });
})();
</script>"""


def media_status(html: str | Path, timeout: float = 120.0, browser: str | None = None) -> dict:
    """Open a copy of the page ``html`` (a file) in headless Chromium with a probe script appended and
    return what the browser loaded: ``{"images": [{"complete", "width", "height", "src"}],
    "videos": [{"readyState", "width", "height", "duration", "error"}]}`` (natural sizes in pixels; a
    video's readyState >= 2 means its first frame was decoded). The page itself is not changed.

    Raises FileNotFoundError when no browser is installed and RuntimeError when it fails.
    """
    import json
    import re

    browser = browser or find_chromium()
    if browser is None:
        raise FileNotFoundError("no chromium executable found (apt-get install chromium)")
    page = Path(html).read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory(prefix="gaitlab-chromium-") as tmp:
        probe = Path(tmp) / "probe.html"
        probe.write_text(page.replace("</body>", _MEDIA_PROBE + "</body>") if "</body>" in page
                         else page + _MEDIA_PROBE, encoding="utf-8")
        profile = Path(tmp) / "profile"
        cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--autoplay-policy=no-user-gesture-required", f"--user-data-dir={profile}",
               "--virtual-time-budget=15000", "--dump-dom", probe.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    m = re.search(r'data-gaitlab-media="([^"]*)"', proc.stdout)
    if not m:
        raise RuntimeError(f"chromium did not report the page's media (exit {proc.returncode}): "
                           f"{proc.stderr.strip()[-800:]}")
    import html as _html

    return json.loads(_html.unescape(m.group(1)))
