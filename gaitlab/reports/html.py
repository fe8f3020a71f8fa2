"""HTML and Markdown writers of a validation report.

``render_html`` gives one self-contained page: inline CSS, every figure embedded as a
``data:image/png;base64`` URI, no scripts and no external references (it opens offline and in a
headless browser). ``render_markdown`` gives the same content with the figures as files next to it.
Both read the JSON-ready report dict of :func:`gaitlab.reports.validation.write_report`.
"""

from __future__ import annotations

import base64
import html as _html
import math

CSS = """
body { font-family: -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; margin: 24px auto; max-width: 1060px;
       color: #222; line-height: 1.4; padding: 0 16px; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ddd; padding-bottom: 4px; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 8px 0 16px; font-size: 0.88em; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; }
th { background: #f3f3f3; } td.l, th.l { text-align: left; }
td.pass { background: #d9f2d9; color: #175e17; font-weight: 600; text-align: center; }
td.warn { background: #fde2c4; color: #8a4500; font-weight: 600; text-align: center; }
tr.info td { color: #666; }
.meta { color: #666; font-size: 0.85em; }
figure { display: inline-block; margin: 8px 12px 16px 0; vertical-align: top; }
figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.85em; color: #555; max-width: 640px; }
ul.verdict li { margin: 4px 0; }
code { background: #f4f4f4; padding: 0 3px; }
"""

GAIT_FIGURES = ("trajectory.png", "distance.png", "attitude.png", "gait_diagram.png", "foot_slip.png")
SWEEP_FIGURES = ("sweep_friction.png", "sweep_timestep.png")
RUN_FIGURES = ("rank_scatter.png", "transfer_matrix.png")


def fmt(v) -> str:
    """A table cell: floats to 3-4 significant figures, None as a dash, booleans as yes/no."""
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return "—"
        a = abs(v)
        if a == 0:
            return "0"
        if a >= 100:
            return f"{v:.1f}"
        if a >= 0.01:
            return f"{v:.3f}"
        return f"{v:.2e}"
    return str(v)


def _e(text) -> str:
    return _html.escape(str(text), quote=True)


def _value(metric: str, engine: str, gait: dict) -> str:
    v = gait["metrics"][engine].get(metric)
    s = fmt(v)
    spread = (gait.get("spread") or {}).get(engine) or {}
    sd = spread.get(metric)
    n = gait.get("seeds", 1)
    if n > 1 and isinstance(v, bool) and isinstance(sd, float):
        s += f" ({round(sd * n)}/{n})"
    elif n > 1 and isinstance(sd, float):
        s += f" ± {fmt(sd)}"
    return s


# ----------------------------------------------------------------------------- tables as rows
def comparison_rows(gait: dict) -> tuple[list[str], list[list[str]], list[str | None], list[bool]]:
    """Header, cells, flag per row and info-row marks of the metric table."""
    engines = gait["backends"]
    ref = engines[0]
    head = ["metric", "unit", *engines]
    head += [f"{e} − {ref}" for e in engines[1:]]
    if len(engines) > 1:
        head += ["tolerance", "flag"]
    rows, flags, info = [], [], []
    for r in gait["comparison"]:
        cells = [r["label"], r["unit"], *[_value(r["metric"], e, gait) for e in engines]]
        cells += [fmt(r["diff"].get(e)) for e in engines[1:]]
        if len(engines) > 1:
            cells += [r["tolerance"] or "info", r["flag"] or ("" if r.get("info") else "—")]
        rows.append(cells)
        flags.append(r["flag"])
        info.append(bool(r.get("info")))
    return head, rows, flags, info


def per_leg_rows(gait: dict) -> tuple[list[str], list[list[str]]]:
    engines = gait["backends"]
    legs = gait["robot"]["legs"]
    head = ["leg"]
    for label in ("duty factor", "slip speed [m/s]", "stance slipping", "slip path [m]"):
        head += [f"{label} {e}" for e in engines]
    rows = []
    for i, leg in enumerate(legs):
        if not gait["robot"]["present"][i]:
            rows.append([f"{leg} (removed)"] + ["—"] * (len(head) - 1))
            continue
        cells = [leg]
        for key in ("duty_factor", "slip_speed_mps", "slip_share", "slip_distance_m"):
            cells += [fmt(gait["metrics"][e][key][i]) for e in engines]
        rows.append(cells)
    return head, rows


def sweep_rows(gait: dict, kind: str) -> tuple[list[str], list[list[str]]]:
    sweeps = gait["sweeps"][kind]
    engines = list(sweeps)
    xkey = "factor" if kind == "friction" else "timestep"
    head = ["friction factor" if kind == "friction" else "timestep [ms]"]
    for label in ("distance [m]", "slip / distance", "flipped"):
        head += [f"{label} {e}" for e in engines]
    xs = [p[xkey] for p in sweeps[engines[0]]]
    rows = []
    for j, x in enumerate(xs):
        cells = [fmt(float(x)) if kind == "friction" else f"{x * 1000:g}"]
        for key in ("distance_m", "slip_distance_ratio", "flipped"):
            cells += [fmt(sweeps[e][j][key]) for e in engines]
        rows.append(cells)
    return head, rows


def run_rows(run: dict, backends: list) -> tuple[list[str], list[list[str]]]:
    head = ["rank", f"recorded on {run['origin']}", "recorded episode [s]"]
    head += [f"score {e}" for e in backends] + [f"distance {e} [m]" for e in backends]
    head += [f"slip / distance {e}" for e in backends]
    rows = []
    for k in range(run["k"]):
        cells = [str(k + 1), fmt(run["recorded"][k]), f"{run['recorded_duration_s'][k]:g}"]
        cells += [fmt(run["scores"][e][k]) for e in backends]
        cells += [fmt(run["distance_m"][e][k]) for e in backends]
        cells += [fmt(run["slip_distance_ratio"][e][k]) for e in backends]
        rows.append(cells)
    return head, rows


def transfer_rows(runs: dict) -> tuple[list[str], list[list[str]]]:
    backends = runs["backends"]
    origin = {r["name"]: r["origin"] for r in runs["runs"]}
    head = ["run (evolved on)"] + [f"scored on {e}" for e in backends]
    rows = [[f"{name} ({origin[name]})"] + [fmt(row[e]) for e in backends] for name, row in runs["transfer"].items()]
    if len(runs["transfer_by_origin"]) > 1:
        for o, row in runs["transfer_by_origin"].items():
            rows.append([f"mean of runs evolved on {o}"] + [fmt(row[e]) for e in backends])
    return head, rows


def episode_label(seed_index: int, seeds: int) -> str:
    """``nominal`` for the first episode of an engine, ``noise seed n`` for the others."""
    return "nominal" if seed_index == 0 else f"noise seed {seed_index}"


def failure_rows(gait: dict) -> tuple[list[str], list[list[str]]]:
    """Every episode (engines x seeds, and the sweep points) that failed as a run would flag it:
    ``unstable`` (the simulation diverged: the shared checks of :mod:`gaitlab.core.checks`) or
    ``flipped``. Empty rows when none did."""
    head = ["engine", "episode", "failure", "forward distance [m]"]
    rows = []
    for e in gait["backends"]:
        reasons = (gait.get("failures") or {}).get(e) or []
        episodes = (gait.get("episodes") or {}).get(e) or []
        for i, why in enumerate(reasons):
            if why:
                dist = episodes[i].get("distance_m") if i < len(episodes) else None
                rows.append([e, episode_label(i, gait.get("seeds", 1)), why, fmt(dist)])
        for kind, xkey in (("friction", "factor"), ("timestep", "timestep")):
            for p in ((gait.get("sweeps") or {}).get(kind) or {}).get(e) or []:
                if p.get("failure"):
                    x = f"x{p[xkey]:g}" if kind == "friction" else f"{p[xkey] * 1000:g} ms"
                    rows.append([e, f"{kind} sweep {x}", p["failure"], fmt(p.get("distance_m"))])
    return head, rows


def subject_lines(gait: dict) -> list[tuple[str, str]]:
    s = gait["subject"]
    defects = ", ".join(d["name"] + "(" + ", ".join(f"{k}={v}" for k, v in d.items() if k != "name") + ")"
                        for d in s["defects"]) or "none (intact)"
    src = s.get("source") or {}
    lines = [("gait", s["label"]), ("source", ", ".join(f"{k}: {v}" for k, v in src.items()) or "—"),
             ("controller", s["controller"]), ("robot", f"{s['robot']} ({gait['robot']['mass_kg']:.3f} kg)"),
             ("damage", defects), ("episode", f"{s['duration_s']:g} s, control period {s['control_dt_s'] * 1000:g} ms"),
             ("engines", ", ".join(gait["backends"]) + f" (differences against {gait['backends'][0]})")]
    if gait["seeds"] > 1:
        lines.append(("seeds", f"{gait['seeds']} episodes per engine: the nominal one and {gait['seeds'] - 1} with "
                               f"servo-command noise (std {gait['noise_std']:g} rad); values are mean ± std"))
    else:
        lines.append(("seeds", "1 (nominal episode only)"))
    t = gait.get("timing_s") or {}
    if t:
        lines.append(("wall time", ", ".join(f"{k} {v:.1f} s" for k, v in t.items())))
    return lines


# ----------------------------------------------------------------------------- HTML
def _table(head, rows, flags=None, info=None, left=1) -> str:
    out = ["<table><thead><tr>"]
    out += [f'<th class="{"l" if i < left else ""}">{_e(h)}</th>' for i, h in enumerate(head)]
    out.append("</tr></thead><tbody>")
    for k, cells in enumerate(rows):
        cls = ' class="info"' if info and info[k] else ""
        out.append(f"<tr{cls}>")
        for i, c in enumerate(cells):
            if flags is not None and i == len(cells) - 1 and flags[k] in ("pass", "warn"):
                out.append(f'<td class="{flags[k]}">{_e(c)}</td>')
            else:
                out.append(f'<td class="{"l" if i < left else ""}">{_e(c)}</td>')
        out.append("</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _img(name: str, caption: str, data: bytes) -> str:
    b64 = base64.b64encode(data).decode("ascii")
    return (f'<figure id="fig-{_e(name[:-4])}"><img alt="{_e(caption)}" src="data:image/png;base64,{b64}">'
            f"<figcaption>{_e(caption)}</figcaption></figure>")


def render_html(data: dict, figures: list[tuple[str, str, bytes]]) -> str:
    figs = {name: (caption, png) for name, caption, png in figures}
    meta = data["meta"]
    gait, runs = data.get("gait"), data.get("runs")
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             '<meta name="viewport" content="width=device-width, initial-scale=1">',
             f"<title>{_e(meta['title'])}</title><style>{CSS}</style></head><body>",
             f"<h1>{_e(meta['title'])}</h1>",
             f'<p class="meta">created {_e(meta["created"])} · '
             + _e(", ".join(f"{k} {v}" for k, v in meta["versions"].items())) + "</p>"]
    if meta.get("command"):
        parts.append(f'<p class="meta">command: <code>{_e(" ".join(map(str, meta["command"])))}</code></p>')

    def figure(name):
        if name in figs:
            parts.append(_img(name, *figs[name]))

    if runs is not None:
        parts.append("<h2>Run folders: top gaits on every engine</h2>")
        parts.append('<ul class="verdict">' + "".join(f"<li>{_e(v)}</li>" for v in runs["verdict"]) + "</ul>")
        for r in runs["runs"]:
            rho = ", ".join(f"{r['reference']} vs {e}: {fmt(v)}" for e, v in r["spearman"].items()) or "—"
            parts.append(f"<h3>{_e(r['name'])}</h3><p>evolved on <b>{_e(r['origin'])}</b> with fitness "
                         f"<code>{_e(r['fitness'])}</code>; {r['k']} best gait(s), {r['duration_s']:g} s episodes; "
                         f"Spearman rank correlation of the scores: {_e(rho)}</p>")
            parts.append(_table(*run_rows(r, runs["backends"])))
        parts.append("<h3>Transfer matrix</h3><p>Score of each run's best gait (rows: the engine it was evolved "
                     "on; columns: the engine it is scored on).</p>")
        parts.append(_table(*transfer_rows(runs)))
        for name in RUN_FIGURES:
            figure(name)
    if gait is not None:
        if runs is not None:
            parts.append(f"<h2>Engine comparison of the {_e(gait['subject']['label'])}</h2>")
        parts.append("<h2>Verdict</h2>")
        parts.append('<ul class="verdict">' + "".join(f"<li>{_e(v)}</li>" for v in gait["verdict"]) + "</ul>")
        fhead, frows = failure_rows(gait)
        if frows:
            parts.append("<h2>Failed episodes</h2><p>Flagged as in a run: <b>unstable</b> (the simulation "
                         "diverged; scored as a failure, its metrics are not physical) or <b>flipped</b>.</p>")
            parts.append(_table(fhead, frows))
        parts.append("<h2>What was run</h2>")
        parts.append(_table(["", ""], [[k, v] for k, v in subject_lines(gait)], left=2))
        parts.append("<h2>Metrics per engine</h2>")
        parts.append("<p>pass: the engines agree within the tolerance (|difference| &le; max(absolute, relative "
                     "&times; larger magnitude)); warn: they do not. Grey rows are shown for information.</p>")
        head, rows, flags, info = comparison_rows(gait)
        parts.append(_table(head, rows, flags, info))
        parts.append("<h3>Per leg</h3>")
        parts.append(_table(*per_leg_rows(gait)))
        parts.append("<h2>Plots</h2>")
        for name in GAIT_FIGURES:
            figure(name)
        if gait.get("sweeps"):
            parts.append("<h2>Sensitivity sweeps</h2>")
            parts.append("<h3>Friction</h3><p>Floor friction multiplied by the factor (the <code>friction</code> "
                         "defect, on top of the gait's damage).</p>")
            parts.append(_table(*sweep_rows(gait, "friction")))
            figure("sweep_friction.png")
            parts.append("<h3>Timestep</h3><p>The backend's physics timestep; the control period is unchanged.</p>")
            parts.append(_table(*sweep_rows(gait, "timestep")))
            figure("sweep_timestep.png")
    parts.append('<p class="meta">Metric definitions and tolerances: docs/validation.md in the gaitlab '
                 "repository.</p></body></html>")
    return "\n".join(parts) + "\n"


# ----------------------------------------------------------------------------- Markdown
def _md_table(head, rows, flags=None) -> str:
    def cell(c):
        return str(c).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for k, cells in enumerate(rows):
        cells = list(cells)
        if flags is not None and flags[k] == "warn":
            cells[-1] = "**warn**"
        lines.append("| " + " | ".join(cell(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def render_markdown(data: dict, figures: list[tuple[str, str, bytes]]) -> str:
    figs = {name: caption for name, caption, _ in figures}
    meta = data["meta"]
    gait, runs = data.get("gait"), data.get("runs")
    out = [f"# {meta['title']}\n", f"created {meta['created']}; "
           + ", ".join(f"{k} {v}" for k, v in meta["versions"].items()) + "\n"]
    if meta.get("command"):
        out.append(f"command: `{' '.join(map(str, meta['command']))}`\n")

    def figure(name):
        if name in figs:
            out.append(f"![{figs[name]}]({name})\n")

    if runs is not None:
        out.append("## Run folders: top gaits on every engine\n")
        out += [f"- {v}" for v in runs["verdict"]]
        out.append("")
        for r in runs["runs"]:
            rho = ", ".join(f"{r['reference']} vs {e}: {fmt(v)}" for e, v in r["spearman"].items()) or "—"
            out.append(f"### {r['name']}\n\nevolved on **{r['origin']}** with fitness `{r['fitness']}`; "
                       f"{r['k']} best gait(s); Spearman rank correlation: {rho}\n")
            out.append(_md_table(*run_rows(r, runs["backends"])))
        out.append("### Transfer matrix\n")
        out.append(_md_table(*transfer_rows(runs)))
        for name in RUN_FIGURES:
            figure(name)
    if gait is not None:
        out.append("## Verdict\n")
        out += [f"- {v}" for v in gait["verdict"]]
        fhead, frows = failure_rows(gait)
        if frows:
            out.append("\n## Failed episodes\n")
            out.append(_md_table(fhead, frows))
        out.append("\n## What was run\n")
        out.append(_md_table(["", ""], [[k, v] for k, v in subject_lines(gait)]))
        out.append("## Metrics per engine\n")
        head, rows, flags, _ = comparison_rows(gait)
        out.append(_md_table(head, rows, flags))
        out.append("### Per leg\n")
        out.append(_md_table(*per_leg_rows(gait)))
        out.append("## Plots\n")
        for name in GAIT_FIGURES:
            figure(name)
        if gait.get("sweeps"):
            out.append("## Sensitivity sweeps\n\n### Friction\n")
            out.append(_md_table(*sweep_rows(gait, "friction")))
            figure("sweep_friction.png")
            out.append("### Timestep\n")
            out.append(_md_table(*sweep_rows(gait, "timestep")))
            figure("sweep_timestep.png")
    return "\n".join(out) + "\n"
