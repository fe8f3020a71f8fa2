"""HTML and Markdown writers of a validation report.

``render_html`` gives one self-contained page from the Jinja2 template
``gaitlab/reports/templates/report.html.j2`` (package data, autoescaped): inline CSS, every figure
embedded as a ``data:image/png;base64`` URI, no scripts and no external references (it opens offline
and in a headless browser). The tables are built here as rows of strings and shared with the Markdown
writer and the terminal summary. ``render_markdown`` gives the same content with the figures as files next to it.
Both read the JSON-ready report dict of :func:`gaitlab.reports.validation.write_report`.
"""

from __future__ import annotations

import base64
import functools
import math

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
    three = len(engines) > 2
    if three:
        head += ["outlier"]
    if len(engines) > 1:
        head += ["tolerance", "flag"]
    rows, flags, info = [], [], []
    for r in gait["comparison"]:
        cells = [r["label"], r["unit"], *[_value(r["metric"], e, gait) for e in engines]]
        cells += [fmt(r["diff"].get(e)) for e in engines[1:]]
        if three:
            cells += [r.get("outlier") or ""]
        if len(engines) > 1:
            cells += [r["tolerance"] or "info", r["flag"] or ("" if r.get("info") else "—")]
        rows.append(cells)
        flags.append(r["flag"])
        info.append(bool(r.get("info")))
    return head, rows, flags, info


def pair_rows(gait: dict) -> tuple[list[str], list[list[str]], list[str | None]]:
    """Header, cells and flag per row of the pairwise agreement table (three engines or more): for every
    compared metric, whether each pair of engines agrees (``agree`` / ``differ``) and the outlier, the one
    engine that disagrees with the others while they agree."""
    from gaitlab.reports.validation.stats import engine_pairs, pair_key

    pairs = engine_pairs(gait["backends"])
    head = ["metric", *[f"{a} – {b}" for a, b in pairs], "outlier"]
    rows, flags = [], []
    for r in gait["comparison"]:
        if r.get("info"):
            continue
        ok = [(r.get("pairs") or {}).get(pair_key(a, b)) for a, b in pairs]
        rows.append([r["label"], *["—" if x is None else "agree" if x else "differ" for x in ok],
                     r.get("outlier") or ""])
        flags.append("warn" if r.get("outlier") else None)
    return head, rows, flags


def outlier_lines(gait: dict) -> list[str]:
    """The verdict's sentences that name an outlier engine (three engines or more), in table order."""
    from gaitlab.reports.validation.verdict import outlier_sentence

    return [outlier_sentence(r, gait["backends"]) for r in gait["comparison"]
            if not r.get("info") and r.get("flag") == "warn" and r.get("outlier")]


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
    ``unstable`` (the simulation diverged: the shared checks of :mod:`gaitlab.engine.checks`) or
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
    if gait.get("models"):
        lines.append(("models", "; ".join(
            f"{e}: {m['mass_kg']:.3f} kg, {m['legs']} legs, {m['joints']} joints, stands at "
            f"{m['standing_height_m']:.3f} m" for e, m in gait["models"].items())))
        approx = [f"{e}: {a}" for e, m in gait["models"].items() for a in m.get("approximations") or ()]
        if approx:
            lines.append(("approximations", "; ".join(approx)))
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
#: The page template (package data ``gaitlab/reports/templates/``), autoescaped.
TEMPLATE = "report.html.j2"


@functools.lru_cache(maxsize=1)
def environment():
    """The Jinja2 environment of the report templates: package data, autoescape on for ``*.html.j2``,
    undefined names an error."""
    import jinja2

    return jinja2.Environment(loader=jinja2.PackageLoader("gaitlab.reports", "templates"),
                              autoescape=jinja2.select_autoescape(enabled_extensions=("html.j2",),
                                                                  default_for_string=True),
                              undefined=jinja2.StrictUndefined, keep_trailing_newline=True)


def html_context(data: dict, figures: list[tuple[str, str, bytes]]) -> dict:
    """What the page template shows: the report dict, its tables as rows of strings, the figures as
    base64 PNGs (``{name: {"caption", "b64"}}``)."""
    meta = data["meta"]
    gait, runs = data.get("gait"), data.get("runs")
    ctx = {"meta": meta, "gait": gait, "runs": runs,
           "versions": ", ".join(f"{k} {v}" for k, v in meta["versions"].items()),
           "command": " ".join(map(str, meta.get("command") or [])),
           "figures": {name: {"caption": caption, "b64": base64.b64encode(png).decode("ascii")}
                       for name, caption, png in figures},
           "gait_figures": GAIT_FIGURES, "run_figures": RUN_FIGURES, "clip": data.get("clip")}
    if runs is not None:
        ctx["run_sections"] = [
            {"name": r["name"], "origin": r["origin"], "fitness": r["fitness"], "k": r["k"],
             "duration": f"{r['duration_s']:g}",
             "rho": ", ".join(f"{r['reference']} vs {e}: {fmt(v)}" for e, v in r["spearman"].items()) or "—",
             "table": run_rows(r, runs["backends"])} for r in runs["runs"]]
        ctx["transfer"] = transfer_rows(runs)
    if gait is not None:
        ctx["failures"] = failure_rows(gait)
        ctx["subject"] = [[k, v] for k, v in subject_lines(gait)]
        ctx["comparison"] = comparison_rows(gait)
        ctx["outliers"] = outlier_lines(gait)
        ctx["pairs"] = pair_rows(gait) if len(gait["backends"]) > 2 else None
        ctx["per_leg"] = per_leg_rows(gait)
        if gait.get("sweeps"):
            ctx["sweep_friction"] = sweep_rows(gait, "friction")
            ctx["sweep_timestep"] = sweep_rows(gait, "timestep")
    return ctx


def render_html(data: dict, figures: list[tuple[str, str, bytes]]) -> str:
    """The self-contained report page of the JSON-ready report dict ``data`` and its ``figures``
    ``(file name, caption, PNG bytes)``, from the template :data:`TEMPLATE`."""
    return environment().get_template(TEMPLATE).render(html_context(data, figures))


# ----------------------------------------------------------------------------- Markdown
def _md_table(head, rows, flags=None) -> str:
    """:func:`gaitlab.reports.tables.markdown_table`, the last cell of each row flagged ``warn`` in bold."""
    from gaitlab.reports.tables import markdown_table

    rows = [list(cells) for cells in rows]
    for k, cells in enumerate(rows):
        if flags is not None and flags[k] == "warn":
            cells[-1] = "**warn**"
    return markdown_table(head, rows)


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
        lines = outlier_lines(gait)
        if lines:
            out.append("## Outliers\n")
            out += [f"- **{v}**" for v in lines]
            out.append("")
        out.append("## Verdict\n")
        out += [f"- {v}" for v in gait["verdict"]]
        clip = data.get("clip")
        if clip:
            out.append("\n## Side by side\n")
            out.append(f"[{', '.join(clip['engines'])} side by side]({clip['file']}) ({clip['note']})\n"
                       if clip.get("file") else f"{clip['note']}\n")
        fhead, frows = failure_rows(gait)
        if frows:
            out.append("\n## Failed episodes\n")
            out.append(_md_table(fhead, frows))
        out.append("\n## What was run\n")
        out.append(_md_table(["", ""], [[k, v] for k, v in subject_lines(gait)]))
        out.append("## Metrics per engine\n")
        head, rows, flags, _ = comparison_rows(gait)
        out.append(_md_table(head, rows, flags))
        if len(gait["backends"]) > 2:
            out.append("### Pairwise agreement\n")
            out.append("The outlier of a metric is the one engine that differs from each of the others while "
                       "they agree with one another.\n")
            ph, prow, _ = pair_rows(gait)
            out.append(_md_table(ph, prow))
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
