"""Every gait law can be evolved: a GA run improves over generation 0 on both engines; sincos options."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.controllers.sincos import SinCosController
from gaitlab.runs.config import RunConfig
from gaitlab.runs.lifecycle import start_run
from gaitlab.runs.store import RunStore


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("controller", ["sine", "sincos", "cpg"])
def test_ga_improves_over_generation_zero(tmp_path, controller, engine):
    cfg = RunConfig(backend=engine, controller=controller, optimizer="ga",
                    optimizer_config={"init": "random", "tmax_jitter": False}, generations=6, seed=1,
                    duration=4.0 if engine == "pybullet" else 10.0)
    result = start_run(cfg, out=tmp_path / "run")
    metrics = RunStore(result.path).read_metrics()
    assert len(metrics) == 6
    assert metrics[-1]["best_so_far"] > metrics[0]["best_score"], [m["best_score"] for m in metrics]


def test_shared_frequency_and_mirror_symmetry_shrink_the_space(robot):
    full = SinCosController(robot)
    t = 0.01 * np.arange(500)
    sizes = {}
    for cfg in ({"shared_frequency": True}, {"symmetry": "mirror-antiphase"},
                {"shared_frequency": True, "symmetry": "mirror-antiphase"}):
        c = SinCosController(robot, cfg)
        sizes[tuple(cfg.items())] = c.space.size
        # the tripod is expressible, and it is exactly the same gait
        np.testing.assert_allclose(c.trajectory(c.preset("tripod"), t), full.trajectory(full.preset("tripod"), t),
                                   atol=1e-12)
    assert list(sizes.values()) == [1 + 5 * 18, 7 * 9, 1 + 5 * 9]
    mirror = SinCosController(robot, {"symmetry": "mirror"})
    z = mirror.space.sample(np.random.default_rng(0), 1)[0]
    q = mirror.trajectory(z, t).reshape(t.size, 6, 3)
    np.testing.assert_array_equal(q[:, 5], q[:, 0])  # FL moves exactly as FR
    np.testing.assert_array_equal(q[:, 3], q[:, 2])  # RL as RR
    assert mirror.presets() == {}  # a tripod is not a mirror gait
    shared = SinCosController(robot, {"shared_frequency": True})
    table = shared.expand(shared.space.sample(np.random.default_rng(1), 2))
    assert np.all(table[..., 1] == table[:, :1, 1]) and np.all(table[..., 4] == table[..., 1])


@pytest.mark.slow
@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("optimizer, options", [("random", {"pop_size": 4}), ("cmaes", {"pop_size": 4})])
def test_every_optimizer_writes_the_same_run_folder(tmp_path, optimizer, options, engine):
    cfg = RunConfig(backend=engine, optimizer=optimizer, optimizer_config=options, generations=2, duration=2.0)
    result = start_run(cfg, out=tmp_path / "run")
    names = sorted(p.name for p in result.path.iterdir())
    assert {"config.json", "metrics.jsonl", "checkpoint.json", "best_gait.json"} <= set(names)
    metrics = RunStore(result.path).read_metrics()
    assert [m["evaluations"] for m in metrics] == [4, 8]
