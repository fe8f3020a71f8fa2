"""The deep Q-network learner (stable-baselines3 DQN) on the Gymnasium environment's discrete actions."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3", reason="the 'dqn' extra (stable-baselines3, torch) is not installed")

from gaitlab.engine.episode import EpisodeSpec, build_episode  # noqa: E402
from gaitlab.formats import plaindata  # noqa: E402
from gaitlab.optimizers.dqn import DQNGait  # noqa: E402

DURATION = 2.0  # s: 10 gait steps of 0.2 s


@pytest.fixture(scope="module")
def episode():
    ep = build_episode(EpisodeSpec(controller="angles", backend="mujoco", duration=DURATION))
    yield ep
    ep.close()


def make_learner(ep, seed):
    opt = DQNGait(ep.controller.space, {"episodes_per_generation": 10}, rng=np.random.default_rng(seed),
                  controller=ep.controller)
    env = opt.make_env(ep.backend.session(ep.model), ep.controller, 0.01, ep.backend.substeps(0.01), DURATION,
                       ep.defects)
    return opt, env


@pytest.mark.slow
def test_dqn_return_improves_over_its_first_episodes_and_resumes_exactly(episode, tmp_path):
    """40 episodes (400 environment steps) with a fixed seed: the last 10 episodes' mean return beats the
    first 10's (the first are mostly random: epsilon decays from 1 over 400 steps). Then a learner restored
    from the plain-data checkpoint continues exactly as the original."""
    opt, env = make_learner(episode, seed=1)
    returns = np.concatenate([opt.learn(env) for _ in range(4)])
    assert returns.shape == (40,)
    early, late = returns[:10].mean(), returns[-10:].mean()
    assert late > early + 0.015, (early, late)  # metres in 2 s
    gait = opt.gait()
    score = episode.evaluator(gait[None], DURATION).scores[0]
    assert score > 0.0  # the greedy gait walks forward open loop

    plaindata.save_plain(tmp_path / "ckpt", opt.state_dict())
    twin, twin_env = make_learner(episode, seed=99)
    twin.load_state_dict(plaindata.load_plain(tmp_path / "ckpt"))
    np.testing.assert_array_equal(twin.learn(twin_env), opt.learn(env))
    np.testing.assert_array_equal(twin.gait(), opt.gait())


@pytest.mark.slow
def test_dqn_runs_and_resumes_from_the_command_line(tmp_path):
    """``gaitlab run --optimizer dqn`` for 2 generations, then ``gaitlab resume --generations 3``: the same records
    as one 3-generation run (the checkpoint holds the network, the replay buffer and every generator)."""
    from gaitlab.cli import main

    args = ["--optimizer", "dqn", "--controller", "angles", "--optimizer-opt", "episodes_per_generation=2",
            "--duration", "1", "--seed", "0", "--quiet"]

    def records(out):
        rec = [json.loads(x) for x in (out / "metrics.jsonl").read_text().splitlines()]
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rec]

    assert main(["run", "--generations", "3", *args, "--out", str(tmp_path / "whole")]) == 0
    assert main(["run", "--generations", "2", *args, "--out", str(tmp_path / "cut")]) == 0
    assert main(["resume", str(tmp_path / "cut"), "--generations", "3", "--quiet"]) == 0
    whole = records(tmp_path / "whole")
    assert [r["evaluations"] for r in whole] == [2, 4, 6]
    assert records(tmp_path / "cut") == whole


@pytest.mark.slow  # a fresh process that renders, then trains
def test_dqn_learns_after_mujoco_rendered_offscreen():
    """In a fresh process: draw a MuJoCo frame offscreen first (EGL loads Mesa's LLVM), then learn a DQN
    generation. With torch's CUDA build, Triton's LLVM used to crash that process (exit 139); the learner
    keeps Triton out where Mesa is loaded. A CPU build of torch has no Triton: the process must simply work."""
    import subprocess
    import sys

    pytest.importorskip("PIL")
    code = """
import numpy as np
from gaitlab.engine.episode import EpisodeSpec, build_episode
from gaitlab.engine.render import RenderOptions, render_episodes
from gaitlab.optimizers.dqn import DQNGait
ep = build_episode(EpisodeSpec(controller="angles", backend="mujoco", duration=1.0))
try:
    render_episodes([ep], ep.controller.preset(next(iter(ep.controller.presets()))),
                    RenderOptions(width=64, height=48, fps=5))
except Exception as exc:  # no EGL on this machine: nothing was loaded, the learner must work all the same
    print("no render:", type(exc).__name__)
opt = DQNGait(ep.controller.space, {"episodes_per_generation": 2}, rng=np.random.default_rng(0), controller=ep.controller)
env = opt.make_env(ep.backend.session(ep.model), ep.controller, 0.01, ep.backend.substeps(0.01), 1.0, ep.defects)
print("returns", opt.learn(env).shape)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "returns (2,)" in proc.stdout, proc.stdout
