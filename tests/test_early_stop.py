"""Early stop of flipped episodes: the same scores and flags, less physics (issue 16).

Random gaits on the study's heavy damage flip often and early. Scored with and without early stop, every
score, failure and flipped flag must be identical, the Rollouts of the episodes that did not flip
bit-identical, and the stopped episodes visibly stopped (their last samples repeat one state).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.engine.episode import EpisodeSpec, build_episode
from gaitlab.engine.scenarios import get_scenario

FIELDS = ("base_pos", "base_quat", "joint_pos", "joint_vel", "joint_torque", "foot_pos", "foot_vel", "foot_contact",
          "unstable")


def heavy(*extra) -> tuple:
    import gaitlab.defects.scenarios  # noqa: F401  (registers the scenarios)

    return tuple(dict(d) for d in get_scenario("study-heavy").defects) + extra


def score_both(spec: EpisodeSpec, n: int, seed: int):
    out = {}
    for es in (False, True):
        ep = build_episode(dataclasses.replace(spec, early_stop=es))
        try:
            params = ep.controller.space.sample(np.random.default_rng(seed), n)
            out[es] = ep.evaluator(params)
        finally:
            ep.close()
    return out[False], out[True]


def check_same(full, stopped) -> None:
    flipped = full.rollout.flipped
    assert 0 < flipped.sum() < len(flipped), "the population must hold both flipped and upright episodes"
    assert np.array_equal(full.scores, stopped.scores)
    assert full.failures == stopped.failures
    assert np.array_equal(flipped, stopped.rollout.flipped)
    assert np.all(full.scores[flipped] == -10.0)
    for f in FIELDS:  # the episodes that ran to the end: bit for bit
        assert np.array_equal(getattr(full.rollout, f)[~flipped], getattr(stopped.rollout, f)[~flipped]), f
    assert np.array_equal(full.measures[~flipped], stopped.measures[~flipped])
    assert np.all(np.isnan(stopped.measures[flipped])) and np.all(np.isfinite(full.measures[flipped]))
    # at least one flipped episode stopped well before the end: its last second repeats one sample
    tails = stopped.rollout.base_pos[flipped, -50:]
    assert np.any(np.all(tails == tails[:, -1:], axis=(1, 2)))
    full_tails = full.rollout.base_pos[flipped, -50:]
    assert not np.any(np.all(full_tails == full_tails[:, -1:], axis=(1, 2)))


@pytest.mark.parametrize("extra,interval", [((), 0.25), (({"name": "fault-at", "at": 0.73, "defect": "weak-motor",
                                                          "leg": 0, "factor": 0.2},), 1.0)],
                         ids=["heavy, 0.25 s segments", "heavy+fault, 1 s segments"])
def test_mujoco_early_stop_keeps_scores(extra, interval):
    spec = EpisodeSpec(defects=heavy(*extra), duration=1.5, measures=("duty-factor",),
                       backend_config={"threads": 2, "stop_interval": interval})
    check_same(*score_both(spec, 6, seed=0))


def test_pybullet_early_stop_keeps_scores():
    spec = EpisodeSpec(defects=heavy(), duration=1.5, backend="pybullet", measures=("duty-factor",))
    check_same(*score_both(spec, 4, seed=0))


def test_early_stop_needs_a_fitness_decided_by_the_flip():
    spec = EpisodeSpec(duration=0.5, early_stop=True, fitness_config={"flipped_score": -5.0})
    with pytest.raises(ConfigError, match="flip decides"):
        build_episode(spec)
