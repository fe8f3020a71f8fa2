"""gaitlab's public contracts: what a plugin package imports.

Everything a backend, controller, optimizer, defect, measure, fitness, robot or scenario plugin needs
is importable from here (the modules underneath are ``gaitlab.api.<module>``)::

    from gaitlab.api import Defect, Optimizer, hookimpl

Names load on first use, so importing one contract does not import them all. This package imports
no engine and nothing else of gaitlab: the evaluation engine (:mod:`gaitlab.engine`),
runs (:mod:`gaitlab.runs`), studies (:mod:`gaitlab.studies`) and the built-in plugins are built on it.
"""

from gaitlab.api._lazy import lazy_names

#: Public name -> the module that defines it.
_HOMES = {
    "Backend": "gaitlab.api.interfaces",
    "BackendCapabilities": "gaitlab.api.interfaces",
    "ClosedLoopController": "gaitlab.api.interfaces",
    "Component": "gaitlab.api.interfaces",
    "ConfigError": "gaitlab.api.errors",
    "Controller": "gaitlab.api.interfaces",
    "Defect": "gaitlab.api.defects",
    "EpisodicLearner": "gaitlab.api.episodic",
    "Fault": "gaitlab.api.defects",
    "Fitness": "gaitlab.api.interfaces",
    "GaitlabError": "gaitlab.api.errors",
    "JOINT_KINDS": "gaitlab.api.robot",
    "LeggedRobot": "gaitlab.api.robot",
    "Measure": "gaitlab.api.measures",
    "ModelEdit": "gaitlab.api.robot",
    "Optimizer": "gaitlab.api.optimizer",
    "OrderError": "gaitlab.api.optimizer",
    "ParamSpace": "gaitlab.api.types",
    "PluginError": "gaitlab.api.errors",
    "PluginFault": "gaitlab.api.faults",
    "Push": "gaitlab.api.defects",
    "Rollout": "gaitlab.api.types",
    "RolloutCost": "gaitlab.api.types",
    "Scenario": "gaitlab.api.scenarios",
    "StepSession": "gaitlab.api.interfaces",
    "hookimpl": "gaitlab.api.hookspecs",
    "hookspec": "gaitlab.api.hookspecs",
}

__all__ = sorted(_HOMES)

__getattr__, __dir__ = lazy_names(__name__, _HOMES, globals())
