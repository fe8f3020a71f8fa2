"""Figures of a validation report, drawn with matplotlib's Agg canvas (no pyplot, no display, no global state).

Each function returns ``(file name, caption, PNG bytes)``; :func:`gait_figures` and :func:`run_figures`
collect every figure of a report. Needs the ``plots`` extra (matplotlib).
"""

from __future__ import annotations

import io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from gaitlab.engine.metrics import SLIP_SPEED_THRESHOLD, euler_angles

DPI = 90
COLORS = {"mujoco": "#1f77b4", "pybullet": "#d62728"}
_CYCLE = ("#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")


def color(engine: str, i: int = 0) -> str:
    return COLORS.get(engine, _CYCLE[i % len(_CYCLE)])


def _figure(w: float = 7.0, h: float = 3.2) -> Figure:
    fig = Figure(figsize=(w, h), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, bbox_inches="tight", metadata={"Software": None})
    return buf.getvalue()


# ----------------------------------------------------------------------------- one gait
def trajectory(report) -> bytes:
    """Base path seen from above, every engine overlaid (noisy seeds thin)."""
    fig = _figure(7.0, 3.6)
    ax = fig.add_subplot()
    for i, (e, sim) in enumerate(report.nominal.items()):
        r = sim.rollout
        c = color(e, i)
        for b in range(1, r.batch_size):
            ax.plot(r.base_pos[b, :, 0], r.base_pos[b, :, 1], color=c, lw=0.6, alpha=0.35)
        x = np.concatenate([[r.base_start[0, 0]], r.base_pos[0, :, 0]])
        y = np.concatenate([[r.base_start[0, 1]], r.base_pos[0, :, 1]])
        ax.plot(x, y, color=c, lw=1.6, label=e)
        ax.plot(x[-1], y[-1], "o", color=c, ms=5)
    ax.plot(0, 0, "k+", ms=9, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (forward) [m]")
    ax.set_ylabel("y (left) [m]")
    ax.set_title("Base trajectory seen from above")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return png(fig)


def distance(report) -> bytes:
    """Forward distance over time."""
    fig = _figure()
    ax = fig.add_subplot()
    for i, (e, sim) in enumerate(report.nominal.items()):
        r = sim.rollout
        for b in range(1, r.batch_size):
            ax.plot(r.t, r.base_pos[b, :, 0] - r.base_start[b, 0], color=color(e, i), lw=0.6, alpha=0.35)
        ax.plot(r.t, r.base_pos[0, :, 0] - r.base_start[0, 0], color=color(e, i), lw=1.6, label=e)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("forward distance [m]")
    ax.set_title("Forward distance over time")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return png(fig)


def attitude(report) -> bytes:
    """Body roll and pitch over time."""
    fig = _figure(7.0, 4.2)
    axes = fig.subplots(2, 1, sharex=True)
    for i, (e, sim) in enumerate(report.nominal.items()):
        r = sim.rollout
        rpy = np.degrees(euler_angles(r.base_quat[0]))
        axes[0].plot(r.t, rpy[:, 0], color=color(e, i), lw=1.0, label=e)
        axes[1].plot(r.t, rpy[:, 1], color=color(e, i), lw=1.0, label=e)
    axes[0].set_ylabel("roll [deg]")
    axes[1].set_ylabel("pitch [deg]")
    axes[1].set_xlabel("time [s]")
    axes[0].set_title("Body roll and pitch")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper right")
    return png(fig)


def gait_diagram(report) -> bytes:
    """Foot contacts over time, one panel per engine (black = on the floor)."""
    engines = list(report.nominal)
    legs = list(report.robot.leg_names)
    fig = _figure(7.0, 1.0 + 1.5 * len(engines))
    axes = np.atleast_1d(fig.subplots(len(engines), 1, sharex=True))
    for ax, e in zip(axes, engines):
        r = report.nominal[e].rollout
        c = r.foot_contact[0].T.astype(float)  # (L, T)
        dt = r.t[0]
        ax.imshow(c, aspect="auto", cmap="Greys", vmin=0, vmax=1, interpolation="nearest",
                  extent=(0.0, r.t[-1] if r.t.size else dt, len(legs) - 0.5, -0.5))
        ax.set_yticks(range(len(legs)))
        ax.set_yticklabels(legs, fontsize=7)
        ax.set_ylabel(e, fontsize=9, color=color(e, engines.index(e)))
    axes[0].set_title("Gait diagram (foot contact)")
    axes[-1].set_xlabel("time [s]")
    return png(fig)


def foot_slip(report) -> bytes:
    """Per leg: mean tangential foot speed while touching, and the share of stance time slipping."""
    engines = list(report.nominal)
    legs = list(report.robot.leg_names)
    fig = _figure(7.0, 3.0)
    ax1, ax2 = fig.subplots(1, 2)
    width = 0.8 / len(engines)
    x = np.arange(len(legs))
    for i, e in enumerate(engines):
        m = report.data["metrics"][e]
        off = (i - (len(engines) - 1) / 2) * width
        ax1.bar(x + off, m["slip_speed_mps"], width, color=color(e, i), label=e)
        ax2.bar(x + off, np.asarray(m["slip_share"]) * 100, width, color=color(e, i), label=e)
    ax1.axhline(SLIP_SPEED_THRESHOLD, color="k", lw=0.8, ls="--", label=f"{SLIP_SPEED_THRESHOLD} m/s")
    for ax in (ax1, ax2):
        ax.set_xticks(x)
        ax.set_xticklabels(legs, fontsize=8)
        ax.grid(alpha=0.3, axis="y")
    ax1.set_ylabel("mean speed in contact [m/s]")
    ax2.set_ylabel("stance time slipping [%]")
    ax1.set_title("Foot slip speed", fontsize=10)
    ax2.set_title("Share of stance slipping", fontsize=10)
    ax1.legend(fontsize=7)
    fig.tight_layout()
    return png(fig)


def _sweep(report, kind: str, xkey: str, xlabel: str, xscale: float = 1.0, title: str = "") -> bytes:
    sweeps = report.data["sweeps"][kind]
    fig = _figure(7.0, 3.0)
    ax1, ax2 = fig.subplots(1, 2)
    for i, (e, points) in enumerate(sweeps.items()):
        xs = [p[xkey] * xscale for p in points]
        d = [p["distance_m"] if p["distance_m"] is not None else np.nan for p in points]
        s = [p["slip_distance_ratio"] if p["slip_distance_ratio"] is not None else np.nan for p in points]
        ax1.plot(xs, d, "o-", color=color(e, i), label=e)
        ax2.plot(xs, s, "o-", color=color(e, i), label=e)
        for x, p in zip(xs, points):
            if p.get("flipped"):
                ax1.plot(x, p["distance_m"], "x", color="k", ms=8)
    ax1.set_xlabel(xlabel)
    ax2.set_xlabel(xlabel)
    ax1.set_ylabel("forward distance [m]")
    ax2.set_ylabel("foot slip / distance")
    ax1.set_title(title, fontsize=10)
    ax2.set_title("Foot slip share of distance", fontsize=10)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=7)
    fig.tight_layout()
    return png(fig)


def gait_figures(report) -> list[tuple[str, str, bytes]]:
    """Every figure of a gait report."""
    seeds = " (thin lines: the noisy seeds)" if report.data.get("seeds", 1) > 1 else ""
    out = [
        ("trajectory.png", f"Base trajectory seen from above{seeds}.", trajectory(report)),
        ("distance.png", "Forward distance over time.", distance(report)),
        ("attitude.png", "Body roll and pitch over time.", attitude(report)),
        ("gait_diagram.png", "Gait diagram: foot contacts of each engine, one above the other.",
         gait_diagram(report)),
        ("foot_slip.png", f"Foot slip per leg (threshold {SLIP_SPEED_THRESHOLD} m/s).", foot_slip(report)),
    ]
    if report.data.get("sweeps"):
        out.append(("sweep_friction.png", "Friction sweep: the floor friction scaled on each engine.",
                    _sweep(report, "friction", "factor", "friction factor", title="Distance vs friction")))
        out.append(("sweep_timestep.png", "Timestep sweep: the physics step on each engine.",
                    _sweep(report, "timestep", "timestep", "physics timestep [ms]", 1000.0,
                           title="Distance vs timestep")))
    return out


# ----------------------------------------------------------------------------- runs
def rank_scatter(runs: dict) -> bytes:
    """Each run's top-k scores: origin engine (x) vs the other engines (y)."""
    fig = _figure(5.0, 4.0)
    ax = fig.add_subplot()
    lo, hi = np.inf, -np.inf
    for j, r in enumerate(runs["runs"]):
        ref = r["reference"]
        x = np.asarray(r["scores"][ref])
        for i, e in enumerate(runs["backends"]):
            if e == ref:
                continue
            y = np.asarray(r["scores"][e])
            rho = r["spearman"].get(e)
            lab = f"{r['name'][-28:]} on {e}" + (f" (rho {rho:.2f})" if rho is not None else "")
            ax.plot(x, y, "o", color=color(e, i + j), alpha=0.8, label=lab)
            lo, hi = min(lo, x.min(), y.min()), max(hi, x.max(), y.max())
    if np.isfinite(lo):
        pad = 0.05 * (hi - lo + 1e-9)
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k--", lw=0.8, label="equal")
    ax.set_xlabel("score on the engine it was evolved on")
    ax.set_ylabel("score on the other engine")
    ax.set_title("Top gaits of each run on both engines")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6)
    return png(fig)


def transfer_matrix(runs: dict) -> bytes:
    """Best-gait score of each run (rows: evolved on) on each engine (columns: scored on)."""
    rows = list(runs["transfer"])
    cols = runs["backends"]
    m = np.array([[runs["transfer"][r][c] for c in cols] for r in rows], dtype=float)
    origin = {r["name"]: r["origin"] for r in runs["runs"]}
    fig = _figure(1.8 + 1.3 * len(cols), 0.9 + 0.45 * len(rows))
    ax = fig.add_subplot()
    im = ax.imshow(m, cmap="viridis", aspect="auto")
    for i in range(len(rows)):
        for j in range(len(cols)):
            ax.text(j, i, f"{m[i, j]:.2f}", ha="center", va="center", fontsize=8,
                    color="w" if m[i, j] < np.nanmean(m) else "k")
    ax.set_xticks(range(len(cols)))
    ax.set_xticklabels([f"scored on\n{c}" for c in cols], fontsize=8)
    ax.set_yticks(range(len(rows)))
    ax.set_yticklabels([f"{r[-22:]}\n(evolved on {origin[r]})" for r in rows], fontsize=7)
    ax.set_title("Transfer matrix (best gait's score)", fontsize=10)
    fig.colorbar(im, ax=ax, shrink=0.8)
    return png(fig)


def run_figures(runs: dict) -> list[tuple[str, str, bytes]]:
    out = []
    if len(runs["backends"]) > 1:
        out.append(("rank_scatter.png", "Scores of each run's top gaits on the engine they were evolved on "
                    "against the other engine.", rank_scatter(runs)))
        out.append(("transfer_matrix.png", "Transfer matrix: each run's best gait (rows: the engine it was "
                    "evolved on) scored on every engine (columns).", transfer_matrix(runs)))
    return out



def map_figure(bmap, title: str = "", labels: tuple[str, ...] = ()) -> Figure:
    """A behaviour-performance map: coverage and QD score against evaluations, and the elites' performance
    over pairs of descriptor dimensions (the best elite of each pair of bins: front legs, middle legs, rear
    legs for the hexapod's duty factors)."""
    import numpy as np
    from matplotlib.figure import Figure as _Figure

    m = bmap.measures.shape[1]
    pairs = [(i, m - 1 - i) for i in range(m // 2)] or [(0, 0)]
    fig = _Figure(figsize=(3.3 * (1 + len(pairs)), 3.2))
    axes = fig.subplots(1, 1 + len(pairs), squeeze=False)[0]
    c = bmap.curves
    ax = axes[0]
    if "evaluations" in c and len(c["evaluations"]):
        evals = np.asarray(c["evaluations"]) / 1000.0  # thousands: long builds' tick labels stay apart
        ax.plot(evals, 100 * np.asarray(c["coverage"]), color="C0", lw=2.5)
        ax.set_ylabel("coverage [% of cells]", color="C0")
        ax2 = ax.twinx()
        ax2.plot(evals, c["qd_score"], color="C1", ls="--")
        ax2.set_ylabel("QD score", color="C1")
    ax.set_xlabel("evaluations [thousands]")
    kept = (f"\n(pruned from {bmap.pruned['of']:,}: score >= {bmap.pruned['min_objective']:g})"
            if bmap.pruned else "")
    ax.set_title(f"{bmap.size:,} elites, {100 * bmap.coverage:.1f} % of {bmap.cells:,}{kept}", fontsize=9)
    labels = list(labels) if len(labels) == m else [f"d{i}" for i in range(m)]
    bins = bmap.bins
    vmax = float(np.max(bmap.objectives)) if bmap.size else 1.0
    for ax, (i, j) in zip(axes[1:], pairs):
        grid = np.full((bins[j], bins[i]), np.nan)
        lo, hi = bmap.ranges[:, 0], bmap.ranges[:, 1]
        bi = np.clip(((bmap.measures[:, i] - lo[i]) / (hi[i] - lo[i]) * bins[i]).astype(int), 0, bins[i] - 1)
        bj = np.clip(((bmap.measures[:, j] - lo[j]) / (hi[j] - lo[j]) * bins[j]).astype(int), 0, bins[j] - 1)
        for a, b, v in zip(bi, bj, bmap.objectives):
            if not np.isfinite(grid[b, a]) or v > grid[b, a]:
                grid[b, a] = v
        im = ax.imshow(grid, origin="lower", extent=(lo[i], hi[i], lo[j], hi[j]), vmin=0, vmax=vmax,
                       cmap="viridis", aspect="auto")
        ax.set_xlabel(f"duty factor {labels[i]}")
        ax.set_ylabel(f"duty factor {labels[j]}")
        fig.colorbar(im, ax=ax, fraction=0.046, label="best elite [m]")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
