"""``gaitlab priors merge``: prior sets over other training damages merged into one; ``gaitlab priors robust``:
specialists scored over servo offsets. On MuJoCo at 1 ms."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.optimizers.maps import load_map

#: The map of these tests: the one scored on MuJoCo alone.
MUJOCO_MAP = "hexapod-sincos-duty"


def _set_with_specialists(bmap, names, rows, path):
    """The map's best 4 elites under the damages ``names``, with the gaits of the map's ``rows`` as specialists
    of the first damage, scored as ``priors evolve`` scores its specialists; written to ``path``."""
    from gaitlab.studies.priors import build_priors, training_damages, write_priors_file
    from gaitlab.studies.specialists import score_gaits

    ps = build_priors(bmap, training_damages(names), top=4)
    gaits = bmap.solutions[rows].copy()
    damaged, damaged_measures, intact, measures = score_gaits(bmap, ps, gaits)
    zeros = np.zeros(len(rows), dtype=np.int64)
    ps = dataclasses.replace(ps, objectives=np.hstack([ps.objectives, damaged]), gaits=gaits, gait_measures=measures,
                             gait_intact=intact, gait_damages=zeros, gait_sources=zeros,
                             damaged_measures=np.concatenate([ps.damaged_measures, damaged_measures], axis=1),
                             evolved={"optimizer": "test", "score_backend": ps.backend})
    return write_priors_file(ps, path)


@pytest.fixture(scope="module")
def two_sets(tmp_path_factory):
    """(map, set A: FR shortened with one specialist, set B: ML and RR lifted with two)."""
    bmap = load_map(MUJOCO_MAP)
    folder = tmp_path_factory.mktemp("merge")
    worst = np.argsort(bmap.objectives, kind="stable")
    a = _set_with_specialists(bmap, ["shortened:FR"], worst[:1], folder / "a.npz")
    b = _set_with_specialists(bmap, ["lifted:ML", "lifted:RR"], worst[1:3], folder / "b.npz")
    return bmap, a, b


def test_a_merged_set_is_the_set_one_build_over_all_the_damages_makes(two_sets, tmp_path):
    """Every score and descriptor of the merged set, the ones copied and the ones played (each set's specialists
    under the other's damages), is the one a single build over the three damages gives; the specialists keep
    their damages, renumbered; the command writes the same set and cleans up its partial files."""
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.studies.merge import merge_priors
    from gaitlab.studies.priors import build_priors, training_damages
    from gaitlab.studies.specialists import score_gaits

    bmap, a, b = two_sets
    sa, sb = load_priors(a), load_priors(b)
    merged = merge_priors(bmap, [sa, sb])
    assert merged.labels == ("shortened:FR", "lifted:ML", "lifted:RR") and merged.n_gaits == 3
    whole = build_priors(bmap, training_damages(["shortened:FR", "lifted:ML", "lifted:RR"]), top=4)
    gaits = np.vstack([sa.gaits, sb.gaits])
    damaged, damaged_measures, _, _ = score_gaits(bmap, whole, gaits)
    assert np.array_equal(merged.gaits, gaits)
    assert np.array_equal(merged.objectives, np.hstack([whole.objectives, damaged]))
    assert np.array_equal(merged.damaged_measures, np.concatenate([whole.damaged_measures, damaged_measures], axis=1))
    assert merged.gait_damages.tolist() == [0, 1, 1] and merged.gait_sources.tolist() == [0, 1, 1]
    assert merged.evolved["merged"] == ["a.npz", "b.npz"]

    proc = subprocess.run([sys.executable, "-m", "gaitlab", "priors", "merge", str(a), str(b), "--map", MUJOCO_MAP,
                           "--out", str(tmp_path / "m.npz")], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    written = load_priors(tmp_path / "m.npz")
    assert np.array_equal(written.objectives, merged.objectives) and written.labels == merged.labels
    assert not list(tmp_path.glob("m.npz.partial*"))


def test_sets_that_do_not_fit_together_are_refused_in_one_line(two_sets):
    """A damage in both sets, other elites, sets without descriptors beside sets with them, one set alone."""
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.studies.merge import check_mergeable

    bmap, a, b = two_sets
    sa, sb = load_priors(a), load_priors(b)
    cases = [([sa, sa], "the training damage shortened:FR of a.npz is in a.npz too"),
             ([sa, dataclasses.replace(sb, rows=sb.rows[::-1].copy())], "b.npz scores other elites of the map"),
             ([sa, dataclasses.replace(sb, damaged_measures=np.zeros((0, 0, 0)))], "do not both hold descriptors"),
             ([sa], "give two or more prior sets, got 1")]
    for sets, message in cases:
        with pytest.raises(ConfigError, match=message) as err:
            check_mergeable(bmap, sets)
        assert "\n" not in str(err.value)


def test_robust_specialists_score_their_mean_over_fixed_servo_offsets(two_sets, tmp_path):
    """Each specialist's score and descriptor under each damage becomes its mean over the offsets (seeds far from
    any benchmark run's), the same as each offset's episode played on its own; the elites keep theirs. A set
    scored so already is refused, and so is merging it (merge first, then score the merged set)."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.runs.build import build_components
    from gaitlab.studies.merge import check_mergeable
    from gaitlab.studies.priors import episode_config
    from gaitlab.studies.robust import SEED0, robust_specialists
    from gaitlab.studies.specialists import add_descriptors

    bmap, a, b = two_sets
    sb = load_priors(b)
    robust = robust_specialists(bmap, sb, std=0.05, repeats=2)
    m = len(sb.rows)
    assert np.array_equal(robust.objectives[:, :m], sb.objectives[:, :m])
    assert np.array_equal(robust.damaged_measures[:, :m], sb.damaged_measures[:, :m])
    assert robust.evolved["robust"] == {"noise": 0.05, "repeats": 2, "seeds": [SEED0, SEED0 + 1], "statistic": "mean"}
    for k, specs in enumerate(sb.damages):
        scores, descriptors = [], []
        for seed in (SEED0, SEED0 + 1):
            cfg = episode_config(bmap, backend="mujoco", fidelity="fine")
            cfg = dataclasses.replace(cfg, defects=tuple(specs) + ({"name": "noise", "std": 0.05, "seed": seed},))
            comps = build_components(cfg, get_registry())
            try:
                result = comps.evaluator(sb.gaits, with_rollout=False)
            finally:
                comps.close()
            scores.append(result.scores)
            descriptors.append(result.measures)
        assert np.allclose(robust.objectives[k, m:], np.mean(scores, axis=0), rtol=0, atol=1e-12)
        assert np.allclose(robust.damaged_measures[k, m:], np.mean(descriptors, axis=0), rtol=0, atol=1e-12)
        assert not np.array_equal(robust.objectives[k, m:], sb.objectives[k, m:])  # the offsets move the robot
    proc = subprocess.run([sys.executable, "-m", "gaitlab", "priors", "robust", str(b), "--map", MUJOCO_MAP, "--std",
                           "0.05", "--repeats", "2", "--out", str(tmp_path / "r.npz")], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert np.array_equal(load_priors(tmp_path / "r.npz").objectives, robust.objectives)
    assert not list(tmp_path.glob("r.npz.partial*"))
    with pytest.raises(ConfigError, match="scored over servo offsets already"):
        robust_specialists(bmap, robust)
    with pytest.raises(ConfigError, match="merge the sets first"):
        check_mergeable(bmap, [load_priors(a), robust])
    with pytest.raises(ConfigError, match="add the descriptors to the set it was made from"):
        add_descriptors(bmap, robust)


@pytest.mark.parametrize("held", ["lifted", "raised"])
def test_the_shipped_unions_are_the_specialists_and_a_held_up_set_merged_and_their_robust_scores_replay(held):
    """``hexapod-sincos-grown-union`` / ``-union-raised``: the shipped shortened-leg specialists' set and the
    lifted-leg / raised-leg set merged (their 32 damages, their 64 specialists, every copied score theirs);
    ``-union-robust`` / ``-union-raised-robust`` the same with each specialist's damaged scores its mean over 5
    servo offsets of 0.02 rad: one of them replayed here (MuJoCo at 1 ms, 5 episodes) gives the recorded mean."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.runs.build import build_components
    from gaitlab.studies.priors import episode_config
    from gaitlab.studies.robust import noise_specs

    name = "union" if held == "lifted" else f"union-{held}"
    spec, held_set = load_priors("hexapod-sincos-grown-specialists"), load_priors(f"hexapod-sincos-grown-{held}")
    union, robust = load_priors(f"hexapod-sincos-grown-{name}"), load_priors(f"hexapod-sincos-grown-{name}-robust")
    bmap = load_map(None)
    m, k = len(spec.rows), len(spec.labels)
    assert union.labels == spec.labels + held_set.labels and union.damages == spec.damages + held_set.damages
    assert np.array_equal(union.objectives[:k, :m], spec.objectives[:, :m])
    assert np.array_equal(union.objectives[k:, :m], held_set.objectives[:, :m])
    assert np.array_equal(union.objectives[:k, m:m + spec.n_gaits], spec.objectives[:, m:])
    assert np.array_equal(union.objectives[k:, m + spec.n_gaits:], held_set.objectives[:, m:])
    assert np.array_equal(union.gaits, np.vstack([spec.gaits, held_set.gaits]))
    assert union.gait_damages.tolist() == spec.gait_damages.tolist() + (held_set.gait_damages + k).tolist()
    assert robust.labels == union.labels and np.array_equal(robust.objectives[:, :m], union.objectives[:, :m])
    assert robust.evolved["robust"]["noise"] == 0.02 and robust.evolved["robust"]["repeats"] == 5
    d = int(union.gait_damages[spec.n_gaits])  # the first held-up-leg specialist (lifted:FR / raised:FR), its damage
    scores = []
    for offset in noise_specs(0.02, 5):
        cfg = episode_config(bmap, backend="mujoco", fidelity="fine")
        comps = build_components(dataclasses.replace(cfg, defects=tuple(union.damages[d]) + (offset,)), get_registry())
        try:
            scores.append(comps.evaluator(union.gaits[spec.n_gaits:spec.n_gaits + 1], with_rollout=False).scores[0])
        finally:
            comps.close()
    assert robust.objectives[d, m + spec.n_gaits] == pytest.approx(np.mean(scores), abs=1e-9)
    assert robust.objectives[d, m + spec.n_gaits] < union.objectives[d, m + spec.n_gaits]  # lifted: 2.34 against 2.81 m, raised: 2.97 against 3.15
