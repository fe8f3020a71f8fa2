"""Compare optimizer variants over several seeds on one harness: every run is an ordinary run folder.

A variant is ``LABEL=OPTIMIZER[:key=value,...]`` (``uniform=ga:crossover=uniform``) or just an optimizer
name. Each (variant, seed) runs into ``<out>/runs/<label>-s<seed>/``; ``summary.json`` is written to
``<out>`` (``gaitlab compare`` adds the learning curves, ``curves.png``). An interrupted comparison continues: finished runs are
kept, unfinished ones are resumed.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gaitlab.api.config import parse_kv
from gaitlab.api.errors import ConfigError
from gaitlab.runs.config import RunConfig
from gaitlab.runs.lifecycle import resume_run, start_run
from gaitlab.runs.store import RunStore


@dataclass(frozen=True)
class Variant:
    label: str
    optimizer: str
    options: dict


def parse_variant(text: str) -> Variant:
    """``"LABEL=OPT:k=v,..."`` or ``"OPT[:k=v]"`` -> Variant."""
    label, sep, rest = text.partition("=")
    if not sep or ":" in label:
        label, rest = "", text
    name, _, opts = rest.partition(":")
    name = name.strip()
    if not name:
        raise ConfigError(f"variant {text!r}: expected LABEL=OPTIMIZER[:key=value,...]")
    options = parse_kv(opts, f"variant {text!r}")
    label = label.strip() or (name if not options else f"{name}[{opts}]")
    return Variant(label, name, options)


def run_comparison(base: RunConfig, variants: list[Variant], seeds: list[int], out: str | Path, registry,
                   progress=None) -> dict:
    """Run every variant with every seed (resuming unfinished runs); returns the summary dict."""
    out = Path(out)
    labels = [v.label for v in variants]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"variant labels must be unique, got {labels}")
    runs: dict[str, list[list[dict]]] = {}
    for v in variants:
        cls = registry.get("optimizer", v.optimizer)
        controller = cls.controller_name or base.controller
        runs[v.label] = []
        for seed in seeds:
            cfg = dataclasses.replace(base, optimizer=v.optimizer, optimizer_config=dict(v.options),
                                      controller=controller, seed=seed, name=f"{v.label}-s{seed}",
                                      controller_config=base.controller_config if controller == base.controller else {})
            path = out / "runs" / f"{_safe(v.label)}-s{seed}"
            store = RunStore(path)
            done = len(store.read_metrics()) if path.exists() else 0
            if not path.exists() or not any(path.iterdir()):
                start_run(cfg, out=path)
            elif done < cfg.generations:
                resume_run(path)
            runs[v.label].append(store.read_metrics())
            if progress is not None:
                progress(v.label, seed, runs[v.label][-1])
    summary = {"base": base.to_dict(), "seeds": seeds, "variants": {}}
    for v in variants:
        finals = np.array([r[-1]["best_so_far"] for r in runs[v.label]])
        summary["variants"][v.label] = {
            "optimizer": v.optimizer, "options": v.options,
            "final_best_mean": float(finals.mean()), "final_best_std": float(finals.std()),
            "final_best_min": float(finals.min()), "final_best_max": float(finals.max()),
            "evaluations": int(runs[v.label][0][-1]["evaluations"]),
        }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    summary["runs"] = runs
    return summary


def _safe(label: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "-", label).strip("-") or "variant"
