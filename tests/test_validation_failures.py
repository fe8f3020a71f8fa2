"""Validation episodes carry a run's failure flags: a diverged episode is flagged ``unstable`` by the
shared checks (:func:`gaitlab.engine.checks.check_rollout`) even where the engine itself does not flag
it, and the report says so (data, verdict, HTML and Markdown)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gaitlab.engine import registry as plugins
from gaitlab.reports import validation as v


@pytest.fixture
def registry(absurd_gains, monkeypatch):
    """The registry with the absurd-gains defect, and backends that never flag divergence themselves."""
    reg = plugins.get_registry()
    for name in ("mujoco", "pybullet"):
        cls = reg.get("backend", name)
        rollout = cls.rollout

        def blind(self, *args, _rollout=rollout, **kwargs):  # an engine without its own divergence check
            r = _rollout(self, *args, **kwargs)
            return dataclasses.replace(r, unstable=np.zeros_like(r.unstable))

        monkeypatch.setattr(cls, "rollout", blind)
    return reg


def _subject(defects, **kw):
    from gaitlab.robots import hexapod

    params = plugins.get_registry().get("controller", "sincos")(hexapod()).preset("tripod")
    return v.Subject(label="tripod", controller="sincos", params=params, defects=defects, duration=0.5, **kw)


@pytest.mark.slow
def test_diverged_episodes_are_flagged_in_the_report(registry, tmp_path):
    pytest.importorskip("matplotlib")
    opts = v.Options(backends=("mujoco", "pybullet"), seeds=2, sweeps=False)
    report = v.validate_gait(_subject([{"name": "absurd-gains"}]), opts, registry=registry)
    data = report.data
    for e in ("mujoco", "pybullet"):
        assert data["failures"][e] == ["unstable", "unstable"]
        assert all(ep["unstable"] for ep in data["episodes"][e])
        assert report.nominal[e].rollout.unstable.all()
        np.testing.assert_array_equal(report.nominal[e].scores, -10.0)  # scored as a run scores it
        assert any(line.startswith(f"On {e} the simulation diverged in 2 of 2 episodes") for line in data["verdict"])
    files = v.write_report(tmp_path / "report", gait=report)
    html = files["report.html"].read_text()
    assert "Failed episodes" in html and html.count(">unstable</td>") == 4
    assert "## Failed episodes" in files["report.md"].read_text()


def test_a_healthy_gait_has_no_failures(registry):
    opts = v.Options(backends=("mujoco",), seeds=1, sweeps=True, frictions=(1.0,), timesteps=(0.002,))
    data = v.validate_gait(_subject([]), opts, registry=registry).data
    assert data["failures"] == {"mujoco": [None]}
    assert data["sweeps"]["friction"]["mujoco"][0]["failure"] is None
    assert not any("diverge" in line for line in data["verdict"])


def test_run_verdict_counts_failed_gaits():
    runs = {"runs": [{"name": "r", "origin": "mujoco", "reference": "mujoco", "k": 3, "spearman": {},
                      "scores": {"mujoco": [1.0, 0.5, -10.0]},
                      "failures": {"mujoco": [None, "flipped", "unstable"]}}]}
    lines = v.run_verdict(runs)
    assert "r: 1 of its 3 gait(s) diverged (flagged unstable) on mujoco and are scored as failures." in lines
    assert "r: 1 of its 3 gait(s) flipped over on mujoco and are scored as failures." in lines


# ------------------------------------------------------------------------ the HTML template
def test_report_template_escapes_and_ships_as_package_data():
    from importlib import resources

    from gaitlab.reports import html

    assert resources.files("gaitlab.reports").joinpath("templates", html.TEMPLATE).is_file()
    data = {"meta": {"title": "<script>alert(1)</script>", "created": "now", "versions": {"gaitlab": "0"},
                     "command": ["gaitlab", "validate", "a&b"]},
            "gait": None, "runs": None, "figures": []}
    page = html.render_html(data, [])
    assert "<script>" not in page and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "a&amp;b" in page and page.startswith("<!DOCTYPE html>")
