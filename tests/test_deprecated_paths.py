"""The import paths that gaitlab 0.1's docs and example plugin taught (``gaitlab.core.*``) still work: each
gives the same object as its new home, with a DeprecationWarning that names the new path."""

from __future__ import annotations

import importlib
import warnings

import pytest

#: Every ``gaitlab.core`` name that docs/, README.md, examples/ or gaitlab.testing documented before the
#: package was split (module, name).
DOCUMENTED = [
    ("hookspecs", "hookimpl"), ("defects", "Defect"), ("defects", "Push"), ("defects", "build_defects"),
    ("measures", "Measure"), ("interfaces", "Backend"), ("interfaces", "Controller"),
    ("interfaces", "ClosedLoopController"), ("interfaces", "Fitness"), ("scenarios", "Scenario"),
    ("executors", "Executor"), ("executors", "SerialExecutor"), ("optimizer", "Optimizer"),
    ("episodic", "EpisodicLearner"), ("episode", "EpisodeSpec"), ("episode", "build_episode"),
    ("evaluate", "Evaluator"), ("fidelity", "resolve_fidelity"), ("fitness", "score_distance"),
    ("fitness", "DistanceFitness"), ("metrics", "basic_metrics"), ("metrics", "mean_slip_distance"),
    ("multi", "MultiEvaluator"), ("multi", "run_variants"), ("plaindata", "roundtrip"),
    ("plugins", "get_registry"), ("render", "FrameStates"), ("render", "RenderUnavailable"),
    ("render", "render_episodes"), ("robot", "LeggedRobot"), ("robot", "ModelEdit"), ("robot", "build_robot"),
    ("runner", "check_budget"), ("runner", "episode_spec"), ("runner", "RunConfig"), ("runner", "start_run"),
    ("runstore", "RunStore"), ("types", "ParamSpace"), ("types", "Rollout"), ("budget", "RolloutCost"),
    ("checks", "check_rollout"), ("errors", "ConfigError"), ("errors", "PluginError"),
]


@pytest.mark.parametrize(("module", "name"), DOCUMENTED, ids=[f"{m}.{n}" for m, n in DOCUMENTED])
def test_a_documented_old_path_imports_with_a_warning_naming_the_new_one(module, name):
    old = importlib.import_module(f"gaitlab.core.{module}")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = vars(old)[name] if name in vars(old) else old.__getattr__(name)
    assert len(caught) == 1 and caught[0].category is DeprecationWarning, caught
    text = str(caught[0].message)
    new_module = text.split(" has moved to ")[1].split(";")[0].rsplit(".", 1)[0]
    assert text.startswith(f"gaitlab.core.{module}.{name} has moved to {new_module}.{name}")
    assert vars(importlib.import_module(new_module))[name] is value


def test_the_public_api_gives_the_contracts():
    import gaitlab.api as api

    for name in api.__all__:
        assert getattr(api, name) is not None  # noqa: B009  (each name loads from its module)
    from gaitlab.api import Defect, Measure, Optimizer, hookimpl
    from gaitlab.api.defects import Defect as D

    assert Defect is D and Measure.__module__ == "gaitlab.api.measures" and Optimizer.__name__ == "Optimizer"
    assert hookimpl.project_name == "gaitlab"


def test_an_unknown_old_name_is_an_attribute_error():
    import gaitlab.core.defects as old

    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        old.__getattr__("Nope")
