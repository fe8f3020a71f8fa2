"""The transfer benchmark: do gaits evolved on one engine keep their score on the other?

For each scenario x training mode x seed it runs the GA (an ordinary, resumable run folder), then plays
the run's best gait on every engine at the reference settings, over the full episode, and records its
score, its foot slip / distance and the run's cost. Training modes (:data:`MODES`):

* ``mujoco``, ``pybullet``: evolved on that engine alone;
* ``both``: scored on both engines, the optimizer sees the minimum (``--backend mujoco,pybullet
  --aggregate min``), the same number of gaits, so the same evaluation budget per engine;
* ``randomized``: evolved on MuJoCo under randomised physics (:data:`RANDOMIZED`, K draws, mean).

The *transfer ratio* of a gait evolved on one engine is its score on the other engine over its score on
its own; for one evolved on both it is its score on the worse engine over the better (what it keeps on
each engine). That last number, *worse / better engine*, is also given for every mode, so that the modes
compare on one scale. A ratio is only defined where the denominator is positive; a gait that goes nowhere, backwards
or flips (-10) on the other engine keeps 0 %. Engine-free until a run starts.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.runs.config import RunConfig

#: The engines every gait is played on.
ENGINES = ("mujoco", "pybullet")
#: Physics ranges of the ``randomized`` mode: +-30 % floor friction, +-20 % servo gains, 70-100 % torque
#: limits, +-10 % body mass, 0-20 ms latency, timestep 1-2 ms.
RANDOMIZED = {"friction": [0.7, 1.3], "gain": [0.8, 1.2], "torque": [0.7, 1.0], "mass": [0.9, 1.1],
              "latency": [0.0, 0.02], "timestep": [0.001, 0.002]}
#: Training mode -> RunConfig fields.
MODES: dict[str, dict[str, Any]] = {
    "mujoco": {"backend": "mujoco"},
    "pybullet": {"backend": "pybullet"},
    "both": {"backend": "mujoco,pybullet", "aggregate": "min"},
    "randomized": {"backend": "mujoco", "randomize": RANDOMIZED, "draws": 4, "aggregate": "mean"},
}


def mode_engines(mode: str) -> tuple[str, ...]:
    """The engines a mode evolves on."""
    from gaitlab.engine.multi import parse_backends

    return parse_backends(MODES[mode]["backend"])


def run_config(scenario: str, mode: str, seed: int, generations: int, init: str = "random",
               duration: float = 10.0, early_stop: bool = True) -> RunConfig:
    """The GA run of one (scenario, mode, seed): the study's GA (population 8) from ``init``."""
    if mode not in MODES:
        raise ConfigError(f"unknown training mode {mode!r}; modes: {', '.join(MODES)}")
    return RunConfig(optimizer="ga", optimizer_config={"init": init}, scenario=scenario, seed=seed,
                     generations=generations, duration=duration, early_stop=early_stop, **MODES[mode])


def play_on_engines(cfg: RunConfig, params: np.ndarray, duration: float) -> dict[str, dict]:
    """The gait (P,) ``params`` of run ``cfg`` on every engine at reference settings (no randomisation, no
    early stop) for ``duration`` [s]: per engine ``score``, ``distance_m``, ``slip_distance_ratio``, ``failure``."""
    import dataclasses

    from gaitlab.engine.metrics import basic_metrics
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import build_components

    out = {}
    for engine in ENGINES:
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


def transfer_ratio(mode: str, played: dict[str, dict]) -> float | None:
    """Other engine / own engine for a one-engine mode; worse / better engine for ``both``; a negative
    numerator (backwards, flipped) counts as 0; None when the denominator is not positive."""
    scores = {e: played[e]["score"] for e in ENGINES}
    own = mode_engines(mode)
    if len(own) == 1:
        num, den = scores[next(e for e in ENGINES if e != own[0])], scores[own[0]]
    else:
        num, den = min(scores.values()), max(scores.values())
    return float(max(num, 0.0) / den) if den > 0 else None


def balance(played: dict[str, dict]) -> float | None:
    """Score on the worse engine over the score on the better (negative counts as 0; None when the better
    is not positive): what a gait keeps on each engine, whatever it was evolved on."""
    scores = [played[e]["score"] for e in ENGINES]
    hi = max(scores)
    return float(max(min(scores), 0.0) / hi) if hi > 0 else None


def _cost(store) -> dict:
    metrics = store.read_metrics()
    gaits = int(metrics[-1]["evaluations"]) if metrics else 0
    return {"gaits": gaits, "wall_s": float(sum(m.get("wall_s", 0.0) for m in metrics))}


def one(scenario: str, mode: str, seed: int, generations: int, out: Path, init: str = "random",
        duration: float = 10.0) -> dict:
    """Run (or continue) one (scenario, mode, seed) into ``out/<scenario>/<mode>/seed<k>`` and play its best
    gait on both engines; the result is cached in the run folder's ``transfer.json``."""
    from gaitlab.engine.multi import run_variants
    from gaitlab.formats.gait import load_gait, write_json_atomic
    from gaitlab.runs.store import RunStore
    from gaitlab.studies.adapt import _run_one

    cfg = run_config(scenario, mode, seed, generations, init, duration)
    path = out / scenario / mode / f"seed{seed}"
    cached = path / "transfer.json"
    if cached.is_file():
        data = json.loads(cached.read_text(encoding="utf-8"))
        if data.get("generations") == generations:
            return data
    path.parent.mkdir(parents=True, exist_ok=True)
    _run_one(cfg, path)
    store = RunStore(path)
    best = load_gait(path / "best_gait.json")
    played = play_on_engines(cfg, np.asarray(best.params, float), duration)
    cost = _cost(store)
    row = {"scenario": scenario, "mode": mode, "seed": seed, "generations": generations, "played": played,
           "transfer_ratio": transfer_ratio(mode, played), "gaits": cost["gaits"],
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


def summarise(rows: list[dict]) -> list[dict]:
    """Per (scenario, mode): medians over seeds of each engine's score and slip, the transfer ratio, cost."""
    out = []
    keys = sorted({(r["scenario"], r["mode"]) for r in rows}, key=lambda k: (k[0], list(MODES).index(k[1])))
    for scen, mode in keys:
        rs = [r for r in rows if r["scenario"] == scen and r["mode"] == mode]
        ratios = [transfer_ratio(mode, r["played"]) for r in rs]  # from the scores (a cached row may predate)
        balances = [balance(r["played"]) for r in rs]
        s = {"scenario": scen, "mode": mode, "seeds": len(rs),
             "transfer_ratio": _median(ratios), "transfer_ratio_iqr": _iqr(ratios),
             "balance": _median(balances), "balance_iqr": _iqr(balances),
             "balance_at_90": sum(b is not None and b >= 0.9 for b in balances),
             "ratio_defined": sum(x is not None for x in ratios),
             "gaits": _median([r["gaits"] for r in rs]), "episodes": _median([r["episodes"] for r in rs]),
             "wall_s": _median([r["wall_s"] for r in rs])}
        for e in ENGINES:
            s[f"{e}_score"] = _median([r["played"][e]["score"] for r in rs])
            s[f"{e}_score_iqr"] = _iqr([r["played"][e]["score"] for r in rs])
            s[f"{e}_slip"] = _median([r["played"][e]["slip_distance_ratio"] for r in rs])
            s[f"{e}_flipped"] = sum(r["played"][e]["failure"] == "flipped" for r in rs)
        out.append(s)
    return out


def _fmt(x, pct: bool = False) -> str:
    if x is None:
        return "-"
    return f"{100 * x:.0f} %" if pct else f"{x:.3f}"


def markdown_table(summary: list[dict]) -> str:
    """The summary as a Markdown table."""
    head = ("| scenario | evolved on | seeds | MuJoCo score [m] | PyBullet score [m] | transfer ratio (IQR) | "
            "worse / better engine (IQR), seeds >= 90 % | "
            "foot slip / distance, MuJoCo / PyBullet | flipped M / P | gaits | episodes | wall [s] |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for s in summary:
        iqr = s["transfer_ratio_iqr"]
        ratio = _fmt(s["transfer_ratio"], True) + (f" ({100 * iqr[0]:.0f}-{100 * iqr[1]:.0f} %)" if iqr else "")
        if s["ratio_defined"] < s["seeds"]:
            ratio += f" [{s['ratio_defined']}/{s['seeds']} defined]"
        b_iqr = s["balance_iqr"]
        bal = (_fmt(s["balance"], True) + (f" ({100 * b_iqr[0]:.0f}-{100 * b_iqr[1]:.0f} %)" if b_iqr else "")
               + f", {s['balance_at_90']}/{s['seeds']}")
        lines.append(f"| {s['scenario']} | {s['mode']} | {s['seeds']} | {_fmt(s['mujoco_score'])} | "
                     f"{_fmt(s['pybullet_score'])} | {ratio} | {bal} | {_fmt(s['mujoco_slip'])} / {_fmt(s['pybullet_slip'])} | "
                     f"{s['mujoco_flipped']} / {s['pybullet_flipped']} | {s['gaits']:.0f} | {s['episodes']:.0f} | "
                     f"{s['wall_s']:.0f} |")
    return head + "\n".join(lines) + "\n"


def plot_transfer(rows: list[dict], path: str | Path) -> None:
    """Own-engine against other-engine score per gait, one panel per scenario (own: MuJoCo for the
    MuJoCo-evolved and randomised, PyBullet for the PyBullet-evolved; for gaits evolved on both, MuJoCo
    against PyBullet); the lines y = x and y = 0.9 x. Scores below -0.3 m (a flip scores -10) are drawn as
    crosses on that floor, so that they do not squash the scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scenarios = sorted({r["scenario"] for r in rows})
    ncols = min(4, len(scenarios))
    nrows = -(-len(scenarios) // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4.6 * ncols, 4.4 * nrows), squeeze=False)
    for ax in axes.flat[len(scenarios):]:
        ax.set_visible(False)
    colors = {"mujoco": "tab:blue", "pybullet": "tab:orange", "both": "tab:green", "randomized": "tab:purple"}
    floor = -0.3  # a flip (-10) or a backwards walk is drawn at this floor, as a cross
    for ax, scen in zip(axes.flat, scenarios):
        hi = 0.5
        for mode in MODES:
            rs = [r for r in rows if r["scenario"] == scen and r["mode"] == mode]
            if not rs:
                continue
            own = "pybullet" if mode == "pybullet" else "mujoco"
            other = "mujoco" if own == "pybullet" else "pybullet"
            x = np.array([r["played"][own]["score"] for r in rs])
            y = np.array([r["played"][other]["score"] for r in rs])
            low = (x < floor) | (y < floor)
            xc, yc = np.maximum(x, floor), np.maximum(y, floor)
            ax.scatter(xc[~low], yc[~low], s=22, color=colors[mode], label=f"{mode} ({own} vs {other})", alpha=0.85)
            if low.any():
                ax.scatter(xc[low], yc[low], s=40, color=colors[mode], marker="x")
            hi = max(hi, float(np.max(x)), float(np.max(y)))
        grid = np.linspace(0, hi, 2)
        ax.plot(grid, grid, "k-", lw=0.8, label="y = x")
        ax.plot(grid, 0.9 * grid, "k--", lw=0.8, label="y = 0.9 x")
        ax.axhline(floor, color="0.6", lw=0.6)
        ax.axvline(floor, color="0.6", lw=0.6)
        ax.set_xlim(floor - 0.05, hi * 1.05)
        ax.set_ylim(floor - 0.05, hi * 1.05)
        ax.set_xlabel("score on the engine it was evolved on [m]")
        ax.set_ylabel("score on the other engine [m]")
        ax.set_title(f"{scen} (x: below {floor} m, e.g. flipped)", fontsize=10)
        ax.grid(alpha=0.3)
    handles = {}
    for ax in axes.flat:  # one legend for every panel's modes
        for h, label in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(label, h)
    fig.legend(list(handles.values()), list(handles), fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_transfer(scenarios: list[str], modes: list[str], seeds: list[int], generations: int, out: str | Path,
                 init: str = "random", duration: float = 10.0,
                 progress: Callable[[dict], None] | None = None) -> dict:
    """Every (scenario, mode, seed) in turn (resumable: finished ones are read back), then ``summary.json``,
    ``transfer.md`` and ``transfer.png`` in ``out``. Seeds go innermost-last, so an interrupted benchmark has
    every mode at the same number of seeds."""

    for m in modes:
        if m not in MODES:
            raise ConfigError(f"unknown training mode {m!r}; modes: {', '.join(MODES)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in seeds:
        for scen in scenarios:
            for mode in modes:
                row = one(scen, mode, seed, generations, out, init, duration)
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
    (out / "transfer.md").write_text(markdown_table(summary), encoding="utf-8")
    try:
        plot_transfer(rows, out / "transfer.png")
    except ImportError:  # matplotlib is the plots extra
        pass
    return data
