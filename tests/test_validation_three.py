"""``gaitlab validate`` on the three engines (MuJoCo, PyBullet, Drake): the report names the outlier of each
metric where two engines agree and the third does not, and headless Chromium shows those sentences.

The subject is the MuJoCo map's (hexapod-sincos-duty) best gait (5 s, no sweeps), whose feet slide on PyBullet and grip
on MuJoCo and Drake. Skipped without pydrake (the README's test install has no Drake)."""

from __future__ import annotations

import html as _html
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")
pytest.importorskip("pydrake")

ENGINES = ["mujoco", "pybullet", "drake"]


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    from gaitlab.formats.gait import Gait
    from gaitlab.optimizers.maps import load_map

    tmp = tmp_path_factory.mktemp("validate3")
    bmap = load_map("hexapod-sincos-duty")  # the map scored on MuJoCo alone
    best = bmap.best()
    gait = tmp / "map_best.json"
    Gait(controller=bmap.controller, params=np.asarray(bmap.solutions[best]),
         controller_config=dict(bmap.controller_config), robot=bmap.robot, duration=bmap.duration,
         control_dt=bmap.control_dt).save(gait)
    out = tmp / "report"
    # no --backends: every installed engine, which here includes Drake
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "validate", str(gait), "--no-sweeps", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "validate: [1/6] mujoco" in proc.stderr  # the progress, one line per step off a terminal
    return out


def outliers(data: dict) -> list[dict]:
    return [r for r in data["gait"]["comparison"] if not r.get("info") and r.get("outlier")]


@pytest.mark.slow
def test_three_engine_report_names_the_outliers(report_dir):
    from gaitlab.reports.validation import outlier_sentence

    data = json.loads((report_dir / "report.json").read_text())
    gait = data["gait"]
    assert gait["backends"] == ENGINES
    for r in gait["comparison"]:
        if not r.get("info"):
            assert set(r["pairs"]) == {"mujoco|pybullet", "mujoco|drake", "pybullet|drake"}
    odd = outliers(data)
    assert odd, "the map's best gait should have an outlier engine"
    sentences = [outlier_sentence(r, ENGINES) for r in odd]
    assert all(s in gait["verdict"] for s in sentences)
    assert any(line.startswith("Where two engines agree and one does not") for line in gait["verdict"])
    md = (report_dir / "report.md").read_text()
    assert "## Outliers" in md and "### Pairwise agreement" in md
    assert all(f"**{s}**" in md for s in sentences)
    page = (report_dir / "report.html").read_text()
    assert "Pairwise agreement" in page and "mujoco – drake" in page


#: Appended to a copy of the page: each outlier sentence's text, box and visibility into an attribute of <body>.
_PROBE = """<script>
window.addEventListener('load', function () {
  var items = Array.prototype.map.call(document.querySelectorAll('ul.outliers li'), function (li) {
    var r = li.getBoundingClientRect(), st = window.getComputedStyle(li);
    return {text: li.innerText, width: r.width, height: r.height, top: r.top + window.scrollY,
            visible: st.visibility === 'visible' && st.display !== 'none' && parseFloat(st.opacity) > 0};
  });
  document.body.setAttribute('data-outliers', JSON.stringify({items: items, body: document.body.innerText}));
});
</script>"""


@pytest.mark.slow
def test_chromium_shows_the_outlier_sentences(report_dir):
    from gaitlab.reports.browser import find_chromium
    from gaitlab.reports.validation import outlier_sentence

    browser = find_chromium()
    if browser is None:
        pytest.skip("chromium is not installed")
    data = json.loads((report_dir / "report.json").read_text())
    sentences = [outlier_sentence(r, ENGINES) for r in outliers(data)]
    page = (report_dir / "report.html").read_text()
    with tempfile.TemporaryDirectory(prefix="gaitlab-chromium-") as tmp:
        probe = Path(tmp) / "probe.html"
        probe.write_text(page.replace("</body>", _PROBE + "</body>"), encoding="utf-8")
        cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               f"--user-data-dir={Path(tmp) / 'profile'}", "--window-size=1200,3000", "--virtual-time-budget=5000",
               "--dump-dom", probe.as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    m = re.search(r'data-outliers="([^"]*)"', proc.stdout)
    assert m, proc.stderr[-2000:]
    shown = json.loads(_html.unescape(m.group(1)))
    texts = [item["text"].strip() for item in shown["items"]]
    assert texts == sentences
    for item in shown["items"]:
        assert item["visible"] and item["width"] > 100 and item["height"] > 5, item
        assert item["top"] < 3000, "the outliers come near the top of the page"
    assert all(s in shown["body"] for s in sentences)  # rendered text, not only markup
