"""Cross-simulator validation: one gait (or a run's best gaits) on several engines, compared metric by metric.

The flow of ``gaitlab validate``::

    Subject (controller, params, robot, defects, duration)
      --simulate on each backend--> Rollouts --basic_metrics--> per-engine metrics
      --compare against TOLERANCES--> a table with differences, pairwise agreement, the outlier engine
                                     (three engines or more) and pass/warn flags
      --sweeps (friction factor, timestep) on each engine--> sensitivity curves
      --verdict--> plain-words conclusions

Everything here is engine-free until :func:`simulate` builds a backend (through the registry); plots
and the HTML / Markdown writers live in :mod:`gaitlab.reports.plots` and :mod:`gaitlab.reports.html`.

Seeds: the engines are deterministic, so ``seeds = N`` runs N episodes per engine: the nominal one
and N - 1 with Gaussian noise on the servo commands (the ``noise`` defect, std ``noise_std`` rad,
noise seeds 1 .. N-1), applied to the controller's targets before the damage's run-time defects.
The table then shows the mean over the N episodes and their standard deviation ("spread"), and a
difference between engines smaller than twice the spread is reported as within the run-to-run noise.

Modules: :mod:`.subject` (what is validated, options, run folders), :mod:`.simulate` (episodes through
the shared :class:`~gaitlab.engine.evaluate.Evaluator`, so they carry a run's failure flags),
:mod:`.stats` (tolerances, aggregation, comparison, rank correlation with ``scipy.stats``),
:mod:`.verdict` (plain-words conclusions), :mod:`.report` (the two validations) and :mod:`.output`
(files). This package re-exports their public names.
"""

from gaitlab.reports.validation.output import default_out, json_ready, write_report
from gaitlab.reports.validation.report import SCHEMA, GaitReport, validate_gait, validate_runs
from gaitlab.reports.validation.simulate import Engines, EpisodeDefects, SimResult, simulate
from gaitlab.reports.validation.stats import (
    INFO_METRICS,
    PER_LEG,
    TOLERANCES,
    Tolerance,
    aggregate,
    agree,
    compare,
    engine_pairs,
    find_outlier,
    pair_key,
    spearman,
)
from gaitlab.reports.validation.subject import (
    DEFAULT_FRICTIONS,
    DEFAULT_NOISE_STD,
    DEFAULT_TIMESTEPS,
    ENGINE_ORDER,
    Options,
    RunEntry,
    Subject,
    check_timesteps,
    installed_backends,
    load_run,
    replace_duration,
    run_subject,
)
from gaitlab.reports.validation.verdict import (
    ENGINE_LABELS,
    SLIP_NOTICEABLE,
    SLIP_RELIES,
    TIMESTEP_SENSITIVE,
    TRANSIENT_S,
    engine_label,
    outlier_sentence,
    run_verdict,
    verdict,
)

__all__ = [
    "DEFAULT_FRICTIONS", "DEFAULT_NOISE_STD", "DEFAULT_TIMESTEPS", "ENGINE_LABELS", "ENGINE_ORDER", "INFO_METRICS",
    "PER_LEG", "SCHEMA", "agree", "engine_label", "engine_pairs", "find_outlier", "installed_backends",
    "outlier_sentence", "pair_key",
    "SLIP_NOTICEABLE", "SLIP_RELIES", "TIMESTEP_SENSITIVE", "TOLERANCES", "TRANSIENT_S", "Engines",
    "EpisodeDefects", "GaitReport", "Options", "RunEntry", "SimResult", "Subject", "Tolerance", "aggregate",
    "check_timesteps", "compare", "default_out", "json_ready", "load_run", "replace_duration", "run_subject",
    "run_verdict", "simulate", "spearman", "validate_gait", "validate_runs", "verdict", "write_report",
]
