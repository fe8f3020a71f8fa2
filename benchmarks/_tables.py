"""Helpers shared by the benchmark scripts: medians over seeds as Markdown rows, and the blocks of docs
they rewrite between markers. (Imported as ``_tables`` by scripts run as ``python benchmarks/NAME.py``.)"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np


def names(text: str, known: list[str], option: str, noun: str) -> list[str]:
    """The comma-separated ``text`` of ``option`` as a list, each one of ``known``; SystemExit naming the
    first unknown ``noun``."""
    got = [x for x in text.split(",") if x]
    bad = sorted(set(got) - set(known))
    if bad:
        raise SystemExit(f"{option}: unknown {noun} {bad[0]!r}; known: {', '.join(known)}")
    return got


def kept_rows(path: Path, rerun) -> list[dict]:
    """The rows of the JSON file ``path`` (``{"rows": [...]}``) that ``rerun(row)`` does not mark for
    running again; [] without the file."""
    return [r for r in (json.loads(path.read_text())["rows"] if path.is_file() else []) if not rerun(r)]


def summarise(rows: list[dict], key: str, names: list[str], scenarios: list[str]) -> list[dict]:
    """Medians over seeds of ``gen0_best``, ``final_best`` (with its IQR) and ``wall_s`` per (scenario,
    ``row[key]``), in the order of ``scenarios`` x ``names``; ``doubled``: seeds whose final best is at
    least twice a positive generation-0 best."""
    out = []
    for scen in scenarios:
        for name in names:
            rs = [r for r in rows if r["scenario"] == scen and r[key] == name]
            if not rs:
                continue
            finals = [r["final_best"] for r in rs]
            out.append({"scenario": scen, key: name, "seeds": len(rs),
                        "gen0_best": float(np.median([r["gen0_best"] for r in rs])),
                        "final_best": float(np.median(finals)),
                        "final_iqr": [float(np.percentile(finals, q)) for q in (25, 75)],
                        "doubled": sum(r["final_best"] >= 2 * r["gen0_best"] and r["gen0_best"] > 0 for r in rs),
                        "wall_s": float(np.median([r["wall_s"] for r in rs]))})
    return out


def table(summary: list[dict], key: str, generations: int) -> str:
    """The Markdown table of :func:`summarise`'s rows."""
    lines = [f"| scenario | {key} | seeds | gen-0 best [m] | best after {generations} gens [m] (IQR) | seeds doubling | "
             "wall per run [s] |",
             "|---|---|---|---|---|---|---|"]
    for s in summary:
        lines.append(f"| {s['scenario']} | `{s[key]}` | {s['seeds']} | {s['gen0_best']:.2f} | "
                     f"{s['final_best']:.2f} ({s['final_iqr'][0]:.2f}-{s['final_iqr'][1]:.2f}) | "
                     f"{s['doubled']}/{s['seeds']} | {s['wall_s']:.0f} |")
    return "\n".join(lines) + "\n"


def replace_block(doc: Path, begin: str, end: str, block: str) -> bool:
    """Rewrite the text between (and with) the markers ``begin`` ... ``end`` of ``doc`` as ``block``;
    False (and nothing written) when the markers are missing."""
    text = doc.read_text(encoding="utf-8")
    if begin not in text or end not in text:
        return False
    doc.write_text(re.sub(re.escape(begin) + ".*?" + re.escape(end), lambda _: block, text, flags=re.S),
                   encoding="utf-8")
    return True
