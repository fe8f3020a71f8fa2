"""The report of one run folder: ``report.html`` (self-contained) and ``report.md`` (figures beside it).

What it shows, from the run folder's files (``config.json``, ``metrics.jsonl``, ``evaluations.jsonl``,
``best_gait.json``, ``status.json``):

* a summary (optimizer, backend, damage, generations, evaluations, best score, stop reason, time);
* the score per generation: the population's best, mean, quartiles and range, and the best so far;
* the population's diversity per generation: the RMS spread of the parameter vectors about their mean,
  each gene scaled by its bound range (0: a converged population, ~0.29: uniform over the bounds);
* the best gait replayed as in an evaluation (the run's episode: robot, damage, controller, backend,
  fitness): its path seen from above, its gait diagram, and a clip of it (MP4, embedded as a ``data:``
  URI where the backend can render here);
* the damage drawn (:func:`gaitlab.robots.diagram.draw_robot`) and the resolved config.

The page has inline CSS, every figure and the clip embedded, no scripts and no external references (it
opens offline and in a headless browser). Needs the ``plots`` extra (matplotlib); the clip, the ``video``
extra.
"""

from __future__ import annotations

import base64
import datetime as _dt
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gaitlab.api.errors import ConfigError, GaitlabError

TEMPLATE = "run_report.html.j2"
FILES = "report_files"
#: Default clip of the best gait: frame size [px] and rate [frames/s] (small: the report embeds it).
CLIP_SIZE, CLIP_FPS = (240, 180), 15.0


@dataclass
class ReportOptions:
    """What the report includes: ``clip`` (render the best gait), its ``clip_size`` (W, H) [px] and
    ``clip_fps``; ``clip_duration`` [s] (None: the gait's episode)."""

    clip: bool = True
    clip_size: tuple[int, int] = CLIP_SIZE
    clip_fps: float = CLIP_FPS
    clip_duration: float | None = None


@dataclass
class RunData:
    """What a run folder holds, read and checked."""

    path: Path
    meta: dict
    config: object  # RunConfig
    metrics: list
    evaluations: list
    status: dict
    best: object = None  # Gait or None
    notes: list = field(default_factory=list)


def read_run(path: str | Path) -> RunData:
    """The run folder at ``path``; ConfigError if it is not one or has no finished generation."""
    from gaitlab.formats.gait import load_gait
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.store import RunStore

    store = RunStore(path)
    config = RunConfig.from_dict(store.read_config())
    meta = json.loads((store.path / "config.json").read_text(encoding="utf-8"))
    metrics = store.read_metrics()
    if not metrics:
        raise ConfigError(f"run folder {str(path)!r} has no finished generation to report")
    best_file = store.path / "best_gait.json"
    best = load_gait(best_file) if best_file.is_file() else None
    return RunData(store.path, meta, config, metrics, store.read_evaluations(), store.read_status(), best)


# ------------------------------------------------------------------------------------- numbers
def generation_scores(evaluations: list) -> dict[int, np.ndarray]:
    """Generation -> (B,) scores of its evaluations."""
    out: dict[int, list] = {}
    for row in evaluations:
        out.setdefault(int(row["generation"]), []).append(float(row["score"]))
    return {g: np.array(v) for g, v in sorted(out.items())}


def diversity(evaluations: list, low: np.ndarray, high: np.ndarray) -> dict[int, float]:
    """Generation -> RMS distance of its (B, P) parameter vectors from their mean, each gene divided by
    its bound range ``high - low`` (P,), over sqrt(P): 0 for identical vectors, 1/sqrt(12) ~ 0.29 for
    vectors uniform over the bounds."""
    span = np.where(high > low, high - low, 1.0)
    groups: dict[int, list] = {}
    for row in evaluations:
        groups.setdefault(int(row["generation"]), []).append(row["params"])
    out = {}
    for g, rows in sorted(groups.items()):
        p = (np.asarray(rows, dtype=float) - low) / span
        out[g] = float(np.sqrt(np.mean(np.var(p, axis=0)))) if p.shape[0] > 1 else 0.0
    return out


# ------------------------------------------------------------------------------------- figures
def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, metadata={"Software": None})  # laid out by tight_layout already
    plt.close(fig)
    return buf.getvalue()


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def scores_figure(metrics: list, scores: dict[int, np.ndarray], unit: str = "m") -> bytes:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.2, 3.6))
    gens = np.array([m["generation"] for m in metrics])
    if scores:
        g = np.array(sorted(scores))
        q = np.array([np.percentile(scores[k], [0, 25, 75, 100]) for k in g])
        ax.fill_between(g, q[:, 0], q[:, 3], color="#1f77b4", alpha=0.12, label="population range")
        ax.fill_between(g, q[:, 1], q[:, 2], color="#1f77b4", alpha=0.3, label="population quartiles")
    ax.plot(gens, [m["mean_score"] for m in metrics], color="#1f77b4", lw=1.2, ls="--", label="population mean")
    ax.plot(gens, [m["best_score"] for m in metrics], color="#1f77b4", lw=1.5, label="population best")
    ax.plot(gens, [m["best_so_far"] for m in metrics], color="#d62728", lw=2, label="best so far")
    keys = sorted({k for m in metrics for k in (m.get("variants") or {})})
    if 1 < len(keys) <= 8:  # a run scored on several engines / physics draws: each one's population best
        for k, color in zip(keys, ("#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
                                   "#17becf")):
            ax.plot(gens, [(m.get("variants") or {}).get(k, {}).get("best", np.nan) for m in metrics], color=color,
                    lw=1, ls=":", label=f"population best on {k}")
    ax.set_xlabel("generation")
    ax.set_ylabel(f"score [{unit}]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title("Score per generation", fontsize=10)
    fig.tight_layout()
    return _png(fig)


def diversity_figure(div: dict[int, float]) -> bytes:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.2, 2.6))
    ax.plot(list(div), list(div.values()), "o-", color="#2ca02c", ms=3)
    ax.axhline(1 / math.sqrt(12), color="0.5", lw=0.8, ls=":", label="uniform over the bounds")
    ax.set_ylim(bottom=0)
    ax.set_xlabel("generation")
    ax.set_ylabel("RMS spread (bound units)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Population diversity", fontsize=10)
    fig.tight_layout()
    return _png(fig)


def path_figure(rollout) -> bytes:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.2, 3.4))
    x = np.concatenate([[rollout.base_start[0, 0]], rollout.base_pos[0, :, 0]])
    y = np.concatenate([[rollout.base_start[0, 1]], rollout.base_pos[0, :, 1]])
    t = np.concatenate([[0.0], rollout.t])
    sc = ax.scatter(x, y, c=t, s=3, cmap="viridis")
    ax.plot(x[0], y[0], "k+", ms=10, label="start")
    ax.plot(x[-1], y[-1], "o", color="#d62728", ms=5, label="end")
    fig.colorbar(sc, ax=ax, label="time [s]", shrink=0.85)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (forward) [m]")
    ax.set_ylabel("y (left) [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Best gait: base path seen from above", fontsize=10)
    fig.tight_layout()
    return _png(fig)


# ------------------------------------------------------------------------------------- the report
def spec_backend(cfg) -> str:
    """The engine a run's best gait is replayed on in its report (the first of several)."""
    from gaitlab.engine.multi import parse_backends

    return parse_backends(cfg.backend)[0]


def _best_episode(data: RunData, registry, options: ReportOptions) -> dict:
    """Replay the best gait on the run's episode: rollout, figures' inputs, the clip (or why there is none)."""
    import dataclasses

    from gaitlab.engine.episode import build_episode
    from gaitlab.engine.render import RenderOptions, RenderUnavailable, render_episodes
    from gaitlab.formats.gait import check_params
    from gaitlab.runs.build import episode_spec

    gait = data.best
    # a run scored on several engines or physics draws is replayed on its first engine's nominal physics
    plain = dataclasses.replace(data.config, backend=spec_backend(data.config), randomize={}, draws=1)
    spec = dataclasses.replace(episode_spec(plain, registry), duration=float(gait.duration))
    ep = build_episode(spec, registry)
    out: dict = {"clip": None, "clip_note": ""}
    try:
        params = check_params(gait, ep.controller, where=f"{data.path / 'best_gait.json'}")
        result = ep.evaluator(params[None])
        out.update(result=result, targets=ep.evaluator.targets(params[None])[0], robot=ep.robot, intact=ep.intact,
                   defects=ep.defects.describe(), duration=float(gait.duration))
        if options.clip:
            w, h = options.clip_size
            try:
                from gaitlab.reports.video import clip_frames, encode_video, video_format

                video_format("best.mp4", w, h)
                if options.clip_duration is not None:
                    ep.close()
                    ep = build_episode(dataclasses.replace(spec, duration=min(float(gait.duration),
                                                                              options.clip_duration)), registry)
                (clip,) = render_episodes([ep], params, RenderOptions(width=w, height=h, fps=options.clip_fps))
                frames = clip_frames([clip])
                out["clip"] = encode_video(frames, options.clip_fps, "mp4")
                out["clip_note"] = (f"{len(frames)} frames {w}x{h} at {options.clip_fps:g} fps on {clip.engine}; "
                                    f"score {clip.score:.4f}")
            except (RenderUnavailable, ConfigError) as exc:
                out["clip_note"] = f"no clip: {exc}"
    finally:
        ep.close()
    return out


def _config_rows(data: RunData, best: dict | None) -> list[list[str]]:
    from gaitlab.engine.multi import describe_search

    cfg = data.config
    last = data.metrics[-1]
    wall = sum(float(m.get("wall_s", 0.0)) for m in data.metrics)
    damage = best["defects"] if best else (cfg.scenario + (f" + {len(cfg.defects)} defects" if cfg.defects else ""))
    rows = [["optimizer", f"{cfg.optimizer} {json.dumps(cfg.optimizer_config) if cfg.optimizer_config else ''}"],
            ["controller", cfg.controller], ["scored on", describe_search(cfg)], ["robot", cfg.robot],
            ["scenario", cfg.scenario], ["damage", damage], ["fitness", cfg.fitness],
            ["episode", f"{cfg.duration:g} s, control every {cfg.control_dt * 1000:g} ms"], ["seed", str(cfg.seed)],
            ["generations", f"{len(data.metrics)} of {cfg.generations}"], ["evaluations", str(last["evaluations"])],
            ["best score", f"{last['best_so_far']:.4f}"],
            ["state", data.status.get("state", "unknown") + (f" ({data.status['stop_reason']})"
                                                             if data.status.get("stop_reason") else "")],
            ["time evaluating", f"{wall:.1f} s"]]
    if data.best is not None and len(data.best.scores) > 1:
        rows.append(["best gait's scores", ", ".join(f"{k} {v:.4f}" for k, v in data.best.scores.items())])
    if best and "result" in best:
        rows.append(["best gait replayed", f"{float(best['result'].scores[0]):.4f} over {best['duration']:g} s"
                                           f" on {spec_backend(cfg)}"])
    return rows


def _generation_rows(data: RunData, scores: dict, div: dict, limit: int = 40) -> tuple[list, list]:
    head = ["generation", "best", "mean", "min", "std", "best so far", "diversity", "flipped", "unstable"]
    metrics = data.metrics
    if len(metrics) > limit:  # first, last and evenly spaced ones in between
        keep = sorted(set(np.linspace(0, len(metrics) - 1, limit).round().astype(int)))
        metrics = [metrics[i] for i in keep]
    rows = []
    for m in metrics:
        g = int(m["generation"])
        s = scores.get(g)
        rows.append([str(g), f"{m['best_score']:.4f}", f"{m['mean_score']:.4f}", f"{m['min_score']:.4f}",
                     "—" if s is None else f"{np.std(s):.4f}", f"{m['best_so_far']:.4f}",
                     "—" if g not in div else f"{div[g]:.3f}", str(m.get("flipped", 0)), str(m.get("unstable", 0))])
    return head, rows


def write_run_report(run_dir: str | Path, out: str | Path | None = None, options: ReportOptions | None = None,
                     registry=None) -> dict[str, Path]:
    """Write ``report.html`` (self-contained), ``report.md`` and ``report_files/`` (the figures and the clip)
    for the run folder ``run_dir`` into ``out`` (default: the run folder). Returns the written files.

    The run folder is read under its shared lock (:meth:`~gaitlab.runs.store.RunStore.reading`: refused in one
    line while a run or resume holds it), and every file is written atomically, so two reports at once never
    tear a page."""
    from gaitlab.runs.store import RunStore

    with RunStore(run_dir).reading("write its report"):
        return _write_run_report(run_dir, out, options, registry)


def _write_run_report(run_dir, out, options, registry) -> dict[str, Path]:
    from gaitlab.engine.registry import get_registry
    from gaitlab.formats.atomic import write_bytes_atomic
    from gaitlab.reports import html
    from gaitlab.reports.gaitplot import gait_figure
    from gaitlab.runs.store import versions

    options = options or ReportOptions()
    registry = registry or get_registry()
    data = read_run(run_dir)
    out = Path(out) if out is not None else data.path
    scores = generation_scores(data.evaluations)
    figures: list[tuple[str, str, bytes]] = [
        ("scores.png", "Score per generation: the population's best, mean, quartiles and range, and the best "
                       "so far", scores_figure(data.metrics, scores))]
    best = None
    if data.best is not None:
        best = _best_episode(data, registry, options)
    div = {}
    if data.evaluations:
        ctrl_cls = registry.get("controller", data.config.controller)
        robot = best["robot"] if best else None
        if robot is None:
            from gaitlab.engine.robots import build_robot

            robot = build_robot(data.config.robot, registry)
        space = ctrl_cls(robot, data.config.controller_config).space
        div = diversity(data.evaluations, np.asarray(space.low), np.asarray(space.high))
        figures.append(("diversity.png", "Population diversity: RMS spread of the parameter vectors about their "
                                         "mean, in units of each gene's bound range", diversity_figure(div)))
    if best is not None:
        from gaitlab.robots.diagram import draw_robot

        ro = best["result"].rollout
        figures.append(("path.png", "The best gait replayed: base path seen from above, coloured by time",
                        path_figure(ro)))
        figures.append(("gait_diagram.png", "The best gait: joint targets (dashed) and angles, and the feet on "
                                            "the floor (stance bars)",
                        _png(gait_figure(ro.t, best["targets"], ro.joint_pos[0], ro.foot_contact[0],
                                         best["robot"].leg_names, title=f"best gait on {spec_backend(data.config)}, "
                                         f"{best['defects']}", leg_joints=best["robot"].leg_joints))))
        try:
            figures.append(("damage.png", f"The damage: {best['defects']} (red square: locked joint, open circle: "
                                          "freed joint, orange: weak servo, blue: slippery foot, dashed: removed leg)",
                            _png(draw_robot(best["robot"], best["intact"], title=best["defects"]))))
        except (AttributeError, TypeError):  # a robot that is not a RobotSpec: no drawing
            pass
    files_dir = out / FILES
    files_dir.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, _, png in figures:
        write_bytes_atomic(files_dir / name, png)
        written[name] = files_dir / name
    clip = best["clip"] if best else None
    if clip is not None:
        write_bytes_atomic(files_dir / "best.mp4", clip)
        written["best.mp4"] = files_dir / "best.mp4"
    validation = data.path / "report" / "report.html"
    context = {
        "title": f"gaitlab run {data.path.name}",
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "versions": ", ".join(f"{k} {v}" for k, v in versions().items()),
        "command": " ".join(map(str, data.meta.get("command") or [])),
        "summary": _config_rows(data, best),
        "generations": _generation_rows(data, scores, div),
        "figures": {n: {"caption": c, "b64": base64.b64encode(p).decode("ascii")} for n, c, p in figures},
        "clip_b64": base64.b64encode(clip).decode("ascii") if clip is not None else None,
        "clip_note": best["clip_note"] if best else "no best gait recorded",
        "config_json": json.dumps(data.meta.get("config", {}), indent=2, sort_keys=True),
        "validation": "report/report.html" if validation.is_file() else None,
    }
    page = html.environment().get_template(TEMPLATE).render(context)
    write_bytes_atomic(out / "report.html", page.encode("utf-8"))
    written["report.html"] = out / "report.html"
    write_bytes_atomic(out / "report.md", _markdown(context, figures, clip is not None).encode("utf-8"))
    written["report.md"] = out / "report.md"
    return written


def _markdown(ctx: dict, figures: list, has_clip: bool) -> str:
    from gaitlab.reports.tables import markdown_table

    lines = [f"# {ctx['title']}\n", f"created {ctx['created']}; {ctx['versions']}\n"]
    if ctx["command"]:
        lines.append(f"command: `{ctx['command']}`\n")
    lines += ["## Summary\n", markdown_table(["", ""], ctx["summary"])]
    lines.append("## The best gait\n")
    lines.append(f"[clip of the best gait]({FILES}/best.mp4) ({ctx['clip_note']})\n" if has_clip
                 else f"{ctx['clip_note']}\n")
    lines.append("## Figures\n")
    lines += [f"![{caption}]({FILES}/{name})\n" for name, caption, _ in figures]
    lines += ["## Generations\n", markdown_table(*ctx["generations"])]
    if ctx["validation"]:
        lines.append(f"Cross-engine validation of this run: [{ctx['validation']}]({ctx['validation']})\n")
    lines += ["## Config\n", "```json", ctx["config_json"], "```", ""]
    return "\n".join(lines)


def report_or_warning(run_dir, options: ReportOptions | None = None) -> tuple[Path | None, str | None]:
    """:func:`write_run_report` for the end of ``gaitlab run``: (the page, None), or (None, why not) when
    the report cannot be made (no matplotlib, a backend that fails to replay): the run itself stands."""
    try:
        return write_run_report(run_dir, options=options)["report.html"], None
    except ImportError as exc:
        return None, f"run report not written ({exc}; pip install 'gaitlab[plots]')"
    except GaitlabError as exc:
        return None, f"run report not written: {exc}"
    except Exception as exc:  # noqa: BLE001 - the run is complete; a failing report must not hide that
        return None, (f"run report not written: internal error {type(exc).__name__}: {exc} "
                      f"('gaitlab --debug report {run_dir}' shows the traceback)")
