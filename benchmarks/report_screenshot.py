"""Render a validation report in headless Chromium and save a screenshot.

    python benchmarks/report_screenshot.py                       # validate --preset tripod, then screenshot
    python benchmarks/report_screenshot.py --report DIR/report.html --png shot.png

Without ``--report`` it runs ``gaitlab validate --preset tripod`` (both engines, full sweeps) into a
temporary folder, prints how long that took (the issue's "under 2 minutes" check) and screenshots it.
Needs chromium (``apt-get install chromium``).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gaitlab.reports.browser import screenshot


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--report", type=Path, default=None, help="report.html to render (default: make one)")
    ap.add_argument("--png", type=Path, default=Path("report_screenshot.png"), help="screenshot file")
    ap.add_argument("--width", type=int, default=1200)
    ap.add_argument("--height", type=int, default=8000)
    ap.add_argument("--validate-args", default="--preset tripod",
                    help="arguments of 'gaitlab validate' when no --report is given")
    args = ap.parse_args()
    report = args.report
    if report is None:
        out = Path(tempfile.mkdtemp(prefix="gaitlab-report-"))
        cmd = [sys.executable, "-m", "gaitlab", "validate", *args.validate_args.split(), "--out", str(out), "--quiet"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True)
        print(f"gaitlab validate {args.validate_args}: {time.perf_counter() - t0:.1f} s wall")
        report = out / "report.html"
    t0 = time.perf_counter()
    png = screenshot(report, args.png, args.width, args.height)
    print(f"screenshot of {report}: {png} ({png.stat().st_size / 1024:.0f} KiB, {time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
