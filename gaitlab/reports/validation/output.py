"""Writing a validation report: ``report.json``, the PNG figures, ``report.html`` (self-contained,
from the Jinja2 template) and ``report.md``."""

from __future__ import annotations

import datetime as _dt
import math
from pathlib import Path

import numpy as np


def default_out(label: str, parent: str | Path = "reports") -> Path:
    """``reports/<timestamp>_validate-<label>``."""
    from gaitlab.runs.store import default_run_dir

    return default_run_dir(parent, f"validate-{label}")


def json_ready(obj):
    """Replace NaN / inf by None and numpy scalars by Python ones, recursively."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_report(out: str | Path, gait=None, runs: dict | None = None,
                 title: str = "gaitlab validation", command: list | None = None,
                 clip: dict | None = None) -> dict[str, Path]:
    """Write ``report.html`` (self-contained but for the clip), ``report.md``, ``report.json`` and the PNG
    figures into ``out``.

    Args:
        gait: a :class:`~gaitlab.reports.validation.report.GaitReport` or None; runs: the dict of
            :func:`~gaitlab.reports.validation.report.validate_runs` or None.
        clip: the record of :func:`~gaitlab.reports.validation.clip.render_side_by_side` (its video already
            in ``out``), shown by the pages through its relative path; None: no clip section.

    Returns the written files by name.
    """
    import json

    from gaitlab.reports import html, plots
    from gaitlab.runs.store import versions

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figures: list[tuple[str, str, bytes]] = []  # (file name, caption, png)
    if gait is not None:
        figures += plots.gait_figures(gait)
    if runs is not None:
        figures += plots.run_figures(runs)
    meta = {"title": title, "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "versions": versions(), "command": list(command or [])}
    data = json_ready({"meta": meta, "gait": gait.data if gait else None, "runs": runs,
                       "figures": [f for f, _, _ in figures], "clip": clip})
    files = {}
    for name, _, png in figures:
        (out / name).write_bytes(png)
        files[name] = out / name
    (out / "report.json").write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    (out / "report.html").write_text(html.render_html(data, figures), encoding="utf-8")
    (out / "report.md").write_text(html.render_markdown(data, figures), encoding="utf-8")
    for name in ("report.json", "report.html", "report.md"):
        files[name] = out / name
    if clip and clip.get("file"):
        files[clip["file"]] = out / clip["file"]
    return files
