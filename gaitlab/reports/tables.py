"""Markdown tables: the one writer every page, report and study table of gaitlab uses.

``markdown_table(["engine", "score [m]"], [["mujoco", "1.23"]])`` gives::

    | engine | score [m] |
    |---|---|
    | mujoco | 1.23 |
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence


def markdown_table(headers: Sequence, rows: Iterable[Sequence]) -> str:
    """A GitHub-flavoured Markdown table of ``headers`` (H,) and ``rows`` (each H cells), one line each, ending
    in a newline. Cells are written with ``str``; a ``|`` inside a cell is escaped."""

    def line(cells) -> str:
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    head = list(headers)
    return "\n".join([line(head), "|" + "|".join("---" for _ in head) + "|", *(line(r) for r in rows)]) + "\n"
