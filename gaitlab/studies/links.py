"""Links from a study's summary (``gaitlab compare``, ``bench adapt``, ``bench transfer``) to the run folders it
summarises and their run reports (``report.html``, ``report.md``), as paths relative to the summary's folder,
so that the summary and its runs can be moved together.

A study does not write run reports itself (:mod:`gaitlab.reports.run_report` replays and draws them; the command
decides whether to): it calls the ``run_report(path)`` callable its caller gives after each run, and links a
report only where its file exists.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

#: The pages of a run report, in a run folder.
REPORT_PAGES = ("report.html", "report.md")

#: What a study calls with each run folder it ran (or read back) so that the run's report exists.
RunReport = Callable[[Path], None]


def _rel(path: Path, start: Path) -> str:
    return Path(os.path.relpath(path, start)).as_posix()


def run_links(run_dir: str | Path, out: str | Path) -> dict:
    """``{"run": RUN, "report_html": RUN/report.html or None, "report_md": RUN/report.md or None}``: the run
    folder and its report pages relative to ``out``, a page None where it does not exist."""
    run_dir, out = Path(run_dir), Path(out)
    links = {"run": _rel(run_dir, out)}
    for page in REPORT_PAGES:
        f = run_dir / page
        links[f"report_{page.split('.')[1]}"] = _rel(f, out) if f.is_file() else None
    return links


def report_run(run_report: RunReport | None, run_dir: str | Path, out: str | Path) -> dict:
    """Call ``run_report(run_dir)`` (when given), then :func:`run_links`."""
    if run_report is not None:
        run_report(Path(run_dir))
    return run_links(run_dir, out)


def link_cell(label: str, links: dict | None) -> str:
    """A Markdown table cell: ``[label](RUN/report.html) ([md](RUN/report.md))``; the run folder where it has
    no report; ``label`` alone without links."""
    if not links:
        return label
    if links.get("report_html"):
        cell = f"[{label}]({links['report_html']})"
        return cell + (f" ([md]({links['report_md']}))" if links.get("report_md") else "")
    if links.get("report_md"):
        return f"[{label}]({links['report_md']})"
    return f"{label} (`{links['run']}`, no report)"


def reports_section(rows: list[tuple[list[str], list[tuple[str, dict | None]]]], head: list[str]) -> str:
    """A Markdown section "Run reports": one table row per summary row, its ``head`` cells, then the row's runs
    as :func:`link_cell` links (``rows``: (cells, [(label, links), ...])); "" where no run has a report."""
    from gaitlab.reports.tables import markdown_table

    if not any(links and (links.get("report_html") or links.get("report_md")) for _, runs in rows for _, links in runs):
        return ""  # no run has a report (a benchmark script's runs, --no-report): nothing to link
    body = [[*cells, " · ".join(link_cell(label, links) for label, links in runs)] for cells, runs in rows]
    return "## Run reports\n\n" + markdown_table([*head, "runs"], body)
