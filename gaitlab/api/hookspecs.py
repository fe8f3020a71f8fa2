"""pluggy hook specifications of gaitlab (project name ``gaitlab``, hooks prefixed ``gaitlab_``).

A plugin is a module (or object) with functions marked ``@gaitlab.api.hookspecs.hookimpl``,
advertised in its package's ``pyproject.toml``::

    [project.entry-points.gaitlab]
    myplugin = "my_package.gaitlab_plugin"

Registration hooks receive a ``register`` callback and call it once per component::

    @hookimpl
    def gaitlab_register_backends(register):
        register("mybackend", "my_package.backend:MyBackend", requires=("myengine",),
                 description="My engine")

The target is a ``"module:attribute"`` string (imported only when used, so a missing engine does
not break the rest) or the class itself. ``requires`` lists the modules it needs, for
``gaitlab plugins`` to report whether it is usable without importing it.
"""

from __future__ import annotations

import pluggy

PROJECT = "gaitlab"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)

#: The component kinds and their registration hooks.
REGISTER_HOOKS = {
    "backend": "gaitlab_register_backends",
    "controller": "gaitlab_register_controllers",
    "optimizer": "gaitlab_register_optimizers",
    "defect": "gaitlab_register_defects",
    "fitness": "gaitlab_register_fitnesses",
    "executor": "gaitlab_register_executors",
    "measure": "gaitlab_register_measures",
    "robot": "gaitlab_register_robots",
    "scenario": "gaitlab_register_scenarios",
}
KINDS = tuple(REGISTER_HOOKS)


@hookspec
def gaitlab_register_backends(register):
    """Register physics backends (subclasses of :class:`gaitlab.api.interfaces.Backend`)."""


@hookspec
def gaitlab_register_controllers(register):
    """Register gait controllers (subclasses of :class:`gaitlab.api.interfaces.Controller`)."""


@hookspec
def gaitlab_register_optimizers(register):
    """Register optimizers (subclasses of :class:`gaitlab.api.optimizer.Optimizer`)."""


@hookspec
def gaitlab_register_defects(register):
    """Register defects (damage models applied to the robot or to its joint targets)."""


@hookspec
def gaitlab_register_fitnesses(register):
    """Register fitness functions (subclasses of :class:`gaitlab.api.interfaces.Fitness`)."""


@hookspec
def gaitlab_register_executors(register):
    """Register executors (objects with a ``concurrent.futures``-style ``map``)."""


@hookspec
def gaitlab_register_measures(register):
    """Register behaviour measures (subclasses of :class:`gaitlab.api.measures.Measure`): functions of a
    Rollout giving (B, M) values with declared labels and bounds, e.g. per-leg duty factors."""


@hookspec
def gaitlab_register_robots(register):
    """Register robots: a name and a factory (``"module:function"``) returning a description that implements
    :class:`gaitlab.api.robot.LeggedRobot` (e.g. a :class:`gaitlab.robots.spec.RobotSpec`)."""


@hookspec
def gaitlab_register_scenarios(register):
    """Register damage scenarios (:class:`gaitlab.api.scenarios.Scenario`, a name and defect specs) or
    families of them (a tuple of Scenarios)."""


@hookspec
def gaitlab_register_commands(cli):
    """Add click commands to the ``gaitlab`` command group ``cli``."""


@hookspec
def gaitlab_run_started(run):
    """A run began; ``run`` is the :class:`gaitlab.runs.config.RunContext` (folder, config)."""


@hookspec
def gaitlab_generation_done(run, record):
    """A generation finished; ``record`` is the dict written to ``metrics.jsonl``."""


@hookspec
def gaitlab_run_finished(run, summary):
    """A run ended; ``summary`` holds the best score, generations, evaluations and stop reason."""
