"""Runs: a RunConfig (:mod:`~gaitlab.runs.config`) built once into its parts (:mod:`~gaitlab.runs.build`),
driven generation by generation (:mod:`~gaitlab.runs.loop`), started, resumed and finished
(:mod:`~gaitlab.runs.lifecycle`), recorded in a run folder of plain data (:mod:`~gaitlab.runs.store`).

Studies and the command line use the public functions re-exported here::

    from gaitlab.runs import RunConfig, start_run
"""

from gaitlab.api._lazy import lazy_names

#: Public name -> the module that defines it (loaded on first use).
_HOMES = {
    "RunConfig": "gaitlab.runs.config",
    "RunResult": "gaitlab.runs.config",
    "RunContext": "gaitlab.runs.config",
    "Components": "gaitlab.runs.build",
    "build_components": "gaitlab.runs.build",
    "check_budget": "gaitlab.runs.build",
    "episode_spec": "gaitlab.runs.build",
    "make_optimizer": "gaitlab.runs.build",
    "start_run": "gaitlab.runs.lifecycle",
    "resume_run": "gaitlab.runs.lifecycle",
    "rescore_at_reference": "gaitlab.runs.lifecycle",
    "RunStore": "gaitlab.runs.store",
    "list_runs": "gaitlab.runs.store",
}

__all__ = sorted(_HOMES)

__getattr__, __dir__ = lazy_names(__name__, _HOMES, globals())
