"""Compare optimizer variants over several seeds on one harness: every run is an ordinary run folder.

A variant is ``LABEL=OPTIMIZER[:key=value,...]`` (``uniform=ga:crossover=uniform``) or just an optimizer
name. Each (variant, seed) runs into ``<out>/runs/<label>-s<seed>/``; ``summary.json`` is written to
``<out>`` with ``summary.md`` (the table, then each run linked to its run report, relative paths:
:mod:`gaitlab.studies.links`); ``gaitlab compare`` adds the learning curves, ``curves.png``. An interrupted
comparison continues: finished runs are kept, unfinished ones are resumed.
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
from gaitlab.runs.resolved import check_resolved, study_advice
from gaitlab.runs.store import RunStore
from gaitlab.studies.links import RunReport, report_run, reports_section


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
                   progress=None, run_report: RunReport | None = None) -> dict:
    """Run every variant with every seed (resuming unfinished runs); returns the summary dict.

    ``run_report(path)`` (optional) is called with each run folder once it is complete (to write its report);
    the summary links each run's report pages that exist (``variants[label]["runs"]``, ``summary.md``)."""
    out = Path(out)
    labels = [v.label for v in variants]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"variant labels must be unique, got {labels}")
    runs: dict[str, list[list[dict]]] = {}
    links: dict[str, list[dict]] = {}
    for v in variants:
        cls = registry.get("optimizer", v.optimizer)
        controller = cls.controller_name or base.controller
        runs[v.label] = []
        links[v.label] = []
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
                resume_run(path, advice=study_advice)
            else:  # finished: read, not resumed, if its plugins still resolve its options as they did
                check_resolved(store, RunConfig.from_dict(store.read_config()), registry, study_advice)
            runs[v.label].append(store.read_metrics())
            links[v.label].append({"seed": seed, **report_run(run_report, path, out)})
            if progress is not None:
                progress(v.label, seed, runs[v.label][-1])
    summary = {"base": base.to_dict(), "seeds": seeds, "variants": {}}
    for v in variants:
        finals = np.array([r[-1]["best_so_far"] for r in runs[v.label]])
        summary["variants"][v.label] = {
            "optimizer": v.optimizer, "options": v.options,
            "final_best_mean": float(finals.mean()), "final_best_std": float(finals.std()),
            "final_best_min": float(finals.min()), "final_best_max": float(finals.max()),
            "evaluations": int(runs[v.label][0][-1]["evaluations"]), "runs": links[v.label],
        }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "summary.md").write_text(summary_markdown(summary), encoding="utf-8")
    summary["runs"] = runs
    return summary


def summary_markdown(summary: dict) -> str:
    """``summary.md``: the final best score of each variant over the seeds, then each run's report."""
    from gaitlab.reports.tables import markdown_table

    n = len(summary["seeds"])
    rows = [[label, v["optimizer"], f"{v['final_best_mean']:.3f}", f"{v['final_best_std']:.3f}",
             f"{v['final_best_min']:.3f}", f"{v['final_best_max']:.3f}", str(v["evaluations"])]
            for label, v in summary["variants"].items()]
    text = f"# Comparison: final best score over {n} seeds\n\n" + markdown_table(
        ["variant", "optimizer", "mean", "std", "min", "max", "evaluations"], rows)
    runs = [([label], [(f"seed {r['seed']}", r) for r in v["runs"]]) for label, v in summary["variants"].items()]
    return text + "\n" + reports_section(runs, ["variant"])


def _safe(label: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.-]+", "-", label).strip("-") or "variant"
