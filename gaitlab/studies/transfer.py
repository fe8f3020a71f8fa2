"""The transfer benchmark: do gaits evolved on one engine keep their score on the others?

For each scenario x training mode x seed it runs the GA (an ordinary, resumable run folder), then plays
the run's best gait on every installed engine (:func:`played_engines`: MuJoCo, PyBullet and, where pydrake
is installed, Drake) at the reference settings, over the full episode, and records its score, its foot
slip / distance and the run's cost. Training modes (:data:`MODES`):

* ``mujoco``, ``pybullet``, ``drake``: evolved on that engine alone (the rows of the evolved-on x
  played-on matrix, :func:`matrix_table`);
* ``both``: scored on MuJoCo and PyBullet, the optimizer sees the minimum (``--backend mujoco,pybullet
  --aggregate min``), the same number of gaits, so the same evaluation budget per engine; ``all``: the
  same on the three engines;
* ``randomized``: evolved on MuJoCo under randomised physics (:data:`RANDOMIZED`, K draws, mean).

The *transfer ratio* of a gait evolved on one engine is its score on the worst other engine over its
score on its own (:func:`kept` gives it per other engine); for one evolved on several engines it is its
score on the worse of them over the better (what it keeps on each). The *balance*, worse / better over
every engine it is played on, is given for every mode, so that the modes compare on one scale. A ratio is
only defined where the denominator is positive; a gait that goes nowhere, backwards or flips (-10) on the
other engine keeps 0 %. What a mode evolves on comes from its run configuration (its ``backend`` field),
never from its name. Engine-free until a run starts.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.runs.config import RunConfig
from gaitlab.studies.links import report_run, reports_section

#: The engines a gait may be played on, in the order of the tables (those installed are, :func:`played_engines`).
ENGINES = ("mujoco", "pybullet", "drake")
#: Physics ranges of the ``randomized`` mode: +-30 % floor friction, +-20 % servo gains, 70-100 % torque
#: limits, +-10 % body mass, 0-20 ms latency, timestep 1-2 ms.
RANDOMIZED = {"friction": [0.7, 1.3], "gain": [0.8, 1.2], "torque": [0.7, 1.0], "mass": [0.9, 1.1],
              "latency": [0.0, 0.02], "timestep": [0.001, 0.002]}
#: Training mode -> RunConfig fields.
MODES: dict[str, dict[str, Any]] = {
    "mujoco": {"backend": "mujoco"},
    "pybullet": {"backend": "pybullet"},
    "drake": {"backend": "drake"},
    "both": {"backend": "mujoco,pybullet", "aggregate": "min"},
    "all": {"backend": "mujoco,pybullet,drake", "aggregate": "min"},
    "randomized": {"backend": "mujoco", "randomize": RANDOMIZED, "draws": 4, "aggregate": "mean"},
}
#: The modes ``gaitlab bench transfer`` runs by default (those whose engines are all installed).
DEFAULT_MODES = ("mujoco", "pybullet", "drake", "both", "randomized")


def mode_engines(mode: str) -> tuple[str, ...]:
    """The engines a mode evolves on (from its ``backend`` field)."""
    from gaitlab.engine.multi import parse_backends

    return parse_backends(MODES[mode]["backend"])


def installed(engine: str, registry=None) -> bool:
    """Whether the backend ``engine`` is registered and its modules are installed (without importing them)."""
    from gaitlab.engine.registry import get_registry

    specs = (registry or get_registry()).specs["backend"]
    return engine in specs and specs[engine].status()[0]


def played_engines(registry=None) -> tuple[str, ...]:
    """The engines of :data:`ENGINES` that are installed: every best gait is played on each."""
    return tuple(e for e in ENGINES if installed(e, registry))


def default_modes(registry=None) -> list[str]:
    """:data:`DEFAULT_MODES` less those needing an engine that is not installed (Drake without pydrake)."""
    return [m for m in DEFAULT_MODES if all(installed(e, registry) for e in mode_engines(m))]


def run_config(scenario: str, mode: str, seed: int, generations: int, init: str = "random",
               duration: float = 10.0, early_stop: bool = True) -> RunConfig:
    """The GA run of one (scenario, mode, seed): the study's GA (population 8) from ``init``."""
    if mode not in MODES:
        raise ConfigError(f"unknown training mode {mode!r}; modes: {', '.join(MODES)}")
    return RunConfig(optimizer="ga", optimizer_config={"init": init}, scenario=scenario, seed=seed,
                     generations=generations, duration=duration, early_stop=early_stop, **MODES[mode])


def play_on_engines(cfg: RunConfig, params: np.ndarray, duration: float,
                    engines: tuple[str, ...] | None = None) -> dict[str, dict]:
    """The gait (P,) ``params`` of run ``cfg`` on every engine of ``engines`` (default :func:`played_engines`)
    at reference settings (no randomisation, no early stop) for ``duration`` [s]: per engine ``score``,
    ``distance_m``, ``slip_distance_ratio``, ``failure``."""
    import dataclasses

    from gaitlab.engine.metrics import basic_metrics
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import build_components

    out = {}
    for engine in engines or played_engines():
        plain = dataclasses.replace(cfg, backend=engine, randomize={}, draws=1, executor="serial", workers=1,
                                    early_stop=False, backend_config={})
        comps = build_components(plain, get_registry())
        try:
            res = comps.evaluator(np.atleast_2d(params), duration)
            m = basic_metrics(res.rollout, 0)
        finally:
            comps.close()
        out[engine] = {"score": float(res.scores[0]), "distance_m": m.get("distance_m"),
                       "slip_distance_ratio": m.get("slip_distance_ratio"), "failure": res.failures[0]}
    return out


def _ratio(num: float, den: float) -> float | None:
    return float(max(num, 0.0) / den) if den > 0 else None


def kept(mode: str, played: dict[str, dict]) -> dict[str, float | None]:
    """For a mode evolved on one engine: per other engine it was played on, its score there over its score on
    its own (negative counts as 0; None when the own score is not positive). Empty for a multi-engine mode."""
    own = mode_engines(mode)
    if len(own) != 1 or own[0] not in played:
        return {}
    den = played[own[0]]["score"]
    return {e: _ratio(p["score"], den) for e, p in played.items() if e != own[0]}


def transfer_ratio(mode: str, played: dict[str, dict]) -> float | None:
    """Worst other engine / own engine for a one-engine mode; worse / better of its own engines for a mode
    evolved on several; a negative numerator (backwards, flipped) counts as 0; None when the denominator is
    not positive."""
    own = mode_engines(mode)
    if len(own) == 1:
        ratios = kept(mode, played)
        if not ratios or any(r is None for r in ratios.values()):
            return None
        return min(ratios.values())
    scores = [played[e]["score"] for e in own if e in played]
    return _ratio(min(scores), max(scores)) if len(scores) > 1 else None


def balance(played: dict[str, dict]) -> float | None:
    """Score on the worst engine over the score on the best (negative counts as 0; None when the best
    is not positive): what a gait keeps on each engine, whatever it was evolved on."""
    scores = [p["score"] for p in played.values()]
    return _ratio(min(scores), max(scores))


def _cost(store) -> dict:
    metrics = store.read_metrics()
    gaits = int(metrics[-1]["evaluations"]) if metrics else 0
    return {"gaits": gaits, "wall_s": float(sum(m.get("wall_s", 0.0) for m in metrics))}


def run_path(out: Path, scenario: str, mode: str, seed: int) -> Path:
    """The run folder of one (scenario, mode, seed) of the benchmark in ``out``."""
    return Path(out) / scenario / mode / f"seed{seed}"


def one(scenario: str, mode: str, seed: int, generations: int, out: Path, init: str = "random",
        duration: float = 10.0) -> dict:
    """Run (or continue) one (scenario, mode, seed) into ``out/<scenario>/<mode>/seed<k>`` and play its best
    gait on every installed engine; the result is cached in the run folder's ``transfer.json`` (played again
    when an engine was installed since)."""
    from gaitlab.engine.multi import run_variants
    from gaitlab.formats.gait import load_gait, write_json_atomic
    from gaitlab.runs.store import RunStore
    from gaitlab.studies.adapt import _run_one

    cfg = run_config(scenario, mode, seed, generations, init, duration)
    path = run_path(out, scenario, mode, seed)
    cached = path / "transfer.json"
    if cached.is_file():
        data = json.loads(cached.read_text(encoding="utf-8"))
        if data.get("generations") == generations and set(played_engines()) <= set(data.get("played", {})):
            from gaitlab.engine.registry import get_registry
            from gaitlab.runs.resolved import check_resolved, study_advice

            store = RunStore(path)  # a run made under other plugin defaults is not reused, nor what it cached
            check_resolved(store, RunConfig.from_dict(store.read_config()), get_registry(), study_advice)
            return data
    path.parent.mkdir(parents=True, exist_ok=True)
    _run_one(cfg, path)
    store = RunStore(path)
    best = load_gait(path / "best_gait.json")
    played = play_on_engines(cfg, np.asarray(best.params, float), duration)
    cost = _cost(store)
    row = {"scenario": scenario, "mode": mode, "seed": seed, "generations": generations, "played": played,
           "transfer_ratio": transfer_ratio(mode, played), "kept": kept(mode, played), "gaits": cost["gaits"],
           "episodes": cost["gaits"] * len(run_variants(cfg)), "wall_s": cost["wall_s"],
           "search_score": best.scores}
    write_json_atomic(cached, row)
    return row


def _median(values) -> float | None:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.median(v)) if v else None


def _iqr(values) -> list[float] | None:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return [float(np.percentile(v, 25)), float(np.percentile(v, 75))] if v else None


def row_engines(rows: list[dict]) -> list[str]:
    """The engines every row was played on, in the order of :data:`ENGINES` (others after, by name)."""
    common = set.intersection(*(set(r["played"]) for r in rows)) if rows else set()
    return sorted(common, key=lambda e: (ENGINES.index(e) if e in ENGINES else len(ENGINES), e))


def summarise(rows: list[dict]) -> list[dict]:
    """Per (scenario, mode): medians over seeds of each engine's score and slip, the transfer ratio, cost."""
    out = []
    order = list(MODES)
    keys = sorted({(r["scenario"], r["mode"]) for r in rows},
                  key=lambda k: (k[0], order.index(k[1]) if k[1] in order else len(order), k[1]))
    engines = row_engines(rows)
    for scen, mode in keys:
        rs = [r for r in rows if r["scenario"] == scen and r["mode"] == mode]
        played = [{e: r["played"][e] for e in engines} for r in rs]
        ratios = [transfer_ratio(mode, p) for p in played]  # from the scores (a cached row may predate)
        balances = [balance(p) for p in played]
        s = {"scenario": scen, "mode": mode, "seeds": len(rs), "engines": engines,
             "evolved_on": list(mode_engines(mode)) if mode in MODES else [],
             "transfer_ratio": _median(ratios), "transfer_ratio_iqr": _iqr(ratios),
             "balance": _median(balances), "balance_iqr": _iqr(balances),
             "balance_at_90": sum(b is not None and b >= 0.9 for b in balances),
             "ratio_defined": sum(x is not None for x in ratios),
             "gaits": _median([r["gaits"] for r in rs]), "episodes": _median([r["episodes"] for r in rs]),
             "wall_s": _median([r["wall_s"] for r in rs])}
        for e in engines:
            s[f"{e}_score"] = _median([p[e]["score"] for p in played])
            s[f"{e}_score_iqr"] = _iqr([p[e]["score"] for p in played])
            s[f"{e}_slip"] = _median([p[e]["slip_distance_ratio"] for p in played])
            s[f"{e}_flipped"] = sum(p[e]["failure"] == "flipped" for p in played)
            if mode in MODES and len(mode_engines(mode)) == 1:
                s[f"{e}_kept"] = _median([kept(mode, p).get(e) for p in played])
        out.append(s)
    return out


def _fmt(x, pct: bool = False) -> str:
    if x is None:
        return "-"
    return f"{100 * x:.0f} %" if pct else f"{x:.3f}"


#: How the engines are named in the tables' headers (a default for the built-ins; others by their name).
LABELS = {"mujoco": "MuJoCo", "pybullet": "PyBullet", "drake": "Drake"}


def _label(engine: str) -> str:
    return LABELS.get(engine, engine)


def markdown_table(summary: list[dict]) -> str:
    """The summary as a Markdown table: one column per engine played on."""
    engines = summary[0]["engines"] if summary else []
    names = [_label(e) for e in engines]
    initials = " / ".join(n[0] for n in names)
    head = ("| scenario | evolved on | seeds | " + " | ".join(f"{n} score [m]" for n in names)
            + " | transfer ratio (IQR) | worse / better engine (IQR), seeds >= 90 % | "
            f"foot slip / distance, {' / '.join(names)} | flipped {initials} | gaits | episodes | wall [s] |\n"
            + "|" + "---|" * (10 + len(engines)) + "\n")
    lines = []
    for s in summary:
        iqr = s["transfer_ratio_iqr"]
        ratio = _fmt(s["transfer_ratio"], True) + (f" ({100 * iqr[0]:.0f}-{100 * iqr[1]:.0f} %)" if iqr else "")
        if s["ratio_defined"] < s["seeds"]:
            ratio += f" [{s['ratio_defined']}/{s['seeds']} defined]"
        b_iqr = s["balance_iqr"]
        bal = (_fmt(s["balance"], True) + (f" ({100 * b_iqr[0]:.0f}-{100 * b_iqr[1]:.0f} %)" if b_iqr else "")
               + f", {s['balance_at_90']}/{s['seeds']}")
        scores = " | ".join(_fmt(s[f"{e}_score"]) for e in engines)
        slips = " / ".join(_fmt(s[f"{e}_slip"]) for e in engines)
        flips = " / ".join(str(s[f"{e}_flipped"]) for e in engines)
        lines.append(f"| {s['scenario']} | {s['mode']} | {s['seeds']} | {scores} | {ratio} | {bal} | {slips} | "
                     f"{flips} | {s['gaits']:.0f} | {s['episodes']:.0f} | {s['wall_s']:.0f} |")
    return head + "\n".join(lines) + "\n"


def matrix_table(summary: list[dict]) -> str:
    """Per scenario, the evolved-on x played-on matrix of the one-engine modes: median score [m] over the
    seeds, and off the diagonal the median share kept of the own-engine score. Empty without such modes."""
    out = []
    for scen in sorted({s["scenario"] for s in summary}):
        rows = [s for s in summary if s["scenario"] == scen and len(s["evolved_on"]) == 1]
        if not rows:
            continue
        engines = rows[0]["engines"]
        out.append(f"{scen}: median score [m] over {rows[0]['seeds']} seed(s) (share of the own-engine score kept)\n")
        out.append("| evolved on \\ played on | " + " | ".join(_label(e) for e in engines) + " |")
        out.append("|---|" + "---|" * len(engines))
        for s in rows:
            own = s["evolved_on"][0]
            cells = [_fmt(s[f"{e}_score"]) + ("" if e == own else f" ({_fmt(s.get(f'{e}_kept'), True)})")
                     for e in engines]
            out.append(f"| {_label(own)} ({s['mode']}) | " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def plot_transfer(rows: list[dict], path: str | Path) -> None:
    """Own-engine against other-engine score per gait, one panel per scenario: x the score on the (first)
    engine the mode evolved on, y the score on each other engine played on (one marker per other engine);
    the lines y = x and y = 0.9 x. Scores below -0.3 m (a flip scores -10) are drawn on that floor, so that
    they do not squash the scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    engines = row_engines(rows)
    scenarios = sorted({r["scenario"] for r in rows})
    ncols = min(4, len(scenarios))
    nrows = -(-len(scenarios) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 4.4 * nrows), squeeze=False)
    for ax in axes.flat[len(scenarios):]:
        ax.set_visible(False)
    modes = [m for m in MODES if any(r["mode"] == m for r in rows)]
    colors = {m: f"C{i}" for i, m in enumerate(modes)}
    markers = dict(zip(engines, "os^Dv<>"))
    floor = -0.3  # a flip (-10) or a backwards walk is drawn at this floor
    for ax, scen in zip(axes.flat, scenarios):
        hi = 0.5
        for mode in modes:
            rs = [r for r in rows if r["scenario"] == scen and r["mode"] == mode]
            own = mode_engines(mode)[0]
            if not rs or own not in engines:
                continue
            x = np.array([r["played"][own]["score"] for r in rs])
            for other in (e for e in engines if e != own):
                y = np.array([r["played"][other]["score"] for r in rs])
                ax.scatter(np.maximum(x, floor), np.maximum(y, floor), s=24, color=colors[mode],
                           marker=markers[other], label=f"{mode} ({own} vs {other})", alpha=0.85)
                hi = max(hi, float(np.max(x)), float(np.max(y)))
        grid = np.linspace(0, hi, 2)
        ax.plot(grid, grid, "k-", lw=0.8, label="y = x")
        ax.plot(grid, 0.9 * grid, "k--", lw=0.8, label="y = 0.9 x")
        ax.axhline(floor, color="0.6", lw=0.6)
        ax.axvline(floor, color="0.6", lw=0.6)
        ax.set_xlim(floor - 0.05, hi * 1.05)
        ax.set_ylim(floor - 0.05, hi * 1.05)
        ax.set_xlabel("score on the engine it was evolved on [m]")
        ax.set_ylabel("score on another engine [m]")
        ax.set_title(f"{scen} (at {floor} m: below, e.g. flipped)", fontsize=10)
        ax.grid(alpha=0.3)
    handles = {}
    for ax in axes.flat:  # one legend for every panel's modes
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    fig.legend(list(handles.values()), list(handles), fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_transfer(scenarios: list[str], modes: list[str], seeds: list[int], generations: int, out: str | Path,
                 init: str = "random", duration: float = 10.0,
                 progress: Callable[[dict], None] | None = None, run_report=None) -> dict:
    """Every (scenario, mode, seed) in turn (resumable: finished ones are read back), then ``summary.json``,
    ``transfer.md`` (the summary and the evolved-on x played-on matrix) and ``transfer.png`` in ``out``. Seeds go innermost-last, so an interrupted benchmark has
    every mode at the same number of seeds. ``run_report(path)`` (optional) is called with each run folder (to
    write its report); each row links its run's report pages that exist (``links``; ``transfer.md``)."""

    for m in modes:
        if m not in MODES:
            raise ConfigError(f"unknown training mode {m!r}; modes: {', '.join(MODES)}")
        missing = [e for e in mode_engines(m) if not installed(e)]
        if missing:
            raise ConfigError(f"training mode {m!r} needs the {', '.join(missing)} backend, which is not installed "
                              f"(pip install 'gaitlab[{missing[0]}]')")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in seeds:
        for scen in scenarios:
            for mode in modes:
                row = one(scen, mode, seed, generations, out, init, duration)
                row = {**row, "links": report_run(run_report, run_path(out, scen, mode, seed), out)}
                rows.append(row)
                if progress is not None:
                    progress(row)
                _write(out, rows, generations, init, duration)
    return _write(out, rows, generations, init, duration)


def _write(out: Path, rows: list[dict], generations: int, init: str, duration: float) -> dict:
    from gaitlab.formats.gait import write_json_atomic

    summary = summarise(rows)
    data = {"schema": "gaitlab.bench_transfer/1", "generations": generations, "init": init, "duration": duration,
            "randomized": RANDOMIZED, "summary": summary, "rows": rows}
    write_json_atomic(out / "summary.json", data)
    matrix = matrix_table(summary)
    runs = [([s["scenario"], s["mode"]], [(f"seed {r['seed']}", r.get("links")) for r in rows
                                          if (r["scenario"], r["mode"]) == (s["scenario"], s["mode"])])
            for s in summary]
    (out / "transfer.md").write_text(markdown_table(summary) + ("\n" + matrix if matrix else "") + "\n"
                                     + reports_section(runs, ["scenario", "evolved on"]), encoding="utf-8")
    try:
        plot_transfer(rows, out / "transfer.png")
    except ImportError:  # matplotlib is the plots extra
        pass
    return data
