"""Figures of one gait (joint trajectories and gait diagram) and of runs (learning curves). matplotlib Agg."""

from __future__ import annotations

import numpy as np

from gaitlab.robots.spec import JOINT_KINDS


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def contact_intervals(contact: np.ndarray, t: np.ndarray) -> list[tuple[float, float]]:
    """Stance intervals [(start, width)] of a (T,) contact flag sampled at times t (T,) [s]."""
    if contact.size == 0:
        return []
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    edges = np.diff(np.concatenate([[0], contact.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(float(t[s] - dt), float((e - s) * dt)) for s, e in zip(starts, ends)]


def gait_figure(t: np.ndarray, targets: np.ndarray, joint_pos: np.ndarray, contact: np.ndarray,
                leg_names: tuple[str, ...], title: str = "", window: float | None = 4.0,
                leg_joints: tuple[tuple[int, ...], ...] | None = None):
    """Joint targets and angles per joint kind, above the gait diagram (stance bars per leg).

    Args:
        t: (T,) sample times [s]; targets, joint_pos: (T, J) [rad]; contact: (T, L) foot on the floor.
        leg_names: (L,) names; window: seconds shown from the end of the episode (None: all).
        leg_joints: (L,) per leg its joint indices (an imported robot's legs of any joints): the rows are
            then the first, second and third joint of each leg, base outwards; default 3 per leg.
    """
    plt = _plt()
    n_l = len(leg_names)
    fig, axes = plt.subplots(4, 1, figsize=(8, 8.5), sharex=True, gridspec_kw={"height_ratios": [1, 1, 1, 1.3]})
    sel = slice(None) if window is None else t >= t[-1] - window
    cmap = plt.get_cmap("tab10")
    generic = leg_joints is not None and any(len(idx) != 3 for idx in leg_joints)
    for k, kind in enumerate(JOINT_KINDS):
        ax = axes[k]
        for leg in range(n_l):
            idx = leg_joints[leg] if leg_joints is not None else range(3 * leg, 3 * leg + 3)
            if k >= len(idx):
                continue
            j = idx[k]
            ax.plot(t[sel], joint_pos[sel, j], color=cmap(leg), lw=1.4, label=leg_names[leg])
            ax.plot(t[sel], targets[sel, j], color=cmap(leg), lw=0.8, ls="--")
        ax.set_ylabel(f"joint {k + 1} [rad]" if generic else f"{kind} [rad]")
        ax.grid(alpha=0.3)
    axes[0].legend(ncol=n_l, fontsize=7, loc="upper right", title="solid: angle, dashed: target", title_fontsize=7)
    ax = axes[3]
    ts = t[sel]
    for leg in range(n_l):
        bars = contact_intervals(contact[sel, leg], ts)
        ax.broken_barh(bars, (n_l - 1 - leg - 0.4, 0.8), color=cmap(leg))
    ax.set_yticks(range(n_l))
    ax.set_yticklabels(list(reversed(leg_names)))
    ax.set_ylabel("stance (foot down)")
    ax.set_xlabel("time [s]")
    ax.set_ylim(-0.6, n_l - 0.4)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def curves_figure(groups: dict[str, list[list[dict]]], x: str = "evaluations", y: str = "best_so_far",
                  title: str = ""):
    """Mean and min-max spread of ``y`` against ``x`` over the runs of each group.

    Args:
        groups: label -> list of runs, each a list of metrics.jsonl records (one per generation).
    """
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4))
    for label, runs in groups.items():
        n = min(len(r) for r in runs)
        xs = np.array([[rec[x] for rec in r[:n]] for r in runs], dtype=float)
        ys = np.array([[rec[y] for rec in r[:n]] for r in runs], dtype=float)
        mean = ys.mean(axis=0)
        line, = ax.plot(xs.mean(axis=0), mean, lw=2, label=f"{label} (n={len(runs)})")
        ax.fill_between(xs.mean(axis=0), ys.min(axis=0), ys.max(axis=0), color=line.get_color(), alpha=0.2)
        if len(runs) > 1:
            sd = ys.std(axis=0)
            ax.plot(xs.mean(axis=0), mean - sd, color=line.get_color(), lw=0.7, ls=":")
            ax.plot(xs.mean(axis=0), mean + sd, color=line.get_color(), lw=0.7, ls=":")
    ax.set_xlabel(x.replace("_", " "))
    ax.set_ylabel(f"{y.replace('_', ' ')} [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or "mean (line), +-1 std (dotted), min-max (band) over seeds", fontsize=9)
    fig.tight_layout()
    return fig
