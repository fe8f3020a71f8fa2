"""Specialists in a prior set (``gaitlab priors evolve``): gaits evolved on the training damages themselves,
searched by ``ite`` beside the map's elites. The search test runs MuJoCo on a small budget."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.optimizers.maps import load_map

#: The map of these tests: the one scored on MuJoCo alone.
MUJOCO_MAP = "hexapod-sincos-duty"


def gaitlab(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def _space(bmap):
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.robots import build_robot

    return SinCosController(build_robot(bmap.robot), bmap.controller_config).space


def _with_specialists(tmp_path):
    """A prior set of the MuJoCo map's best 10 elites under FR and ML shortened (elite j scores j / 10 m under
    both), with two specialists: the map's two worst elites' gaits, at made-up descriptors, the first walking
    5 m with FR shortened (0.5 m with ML), the second 0.2 m with FR and 4 m with ML; both 0.1 m intact."""
    from gaitlab.optimizers.priors import PriorSet
    from gaitlab.studies.priors import training_damages, write_priors_file

    bmap = load_map(MUJOCO_MAP)
    damages = training_damages(["shortened:FR", "shortened:ML"])
    rows = np.argsort(-bmap.objectives, kind="stable")[:10].astype(np.int64)
    worst = np.argsort(bmap.objectives, kind="stable")[:2]
    own = np.tile(np.arange(10.0) / 10, (2, 1))
    objectives = np.hstack([own, np.array([[5.0, 0.2], [0.5, 4.0]])])
    ps = PriorSet(rows=rows, objectives=objectives, labels=tuple(lab for lab, _ in damages),
                  damages=tuple(specs for _, specs in damages), map_digest=bmap.digest(),
                  gaits=bmap.solutions[worst].copy(), gait_measures=np.array([[0.05] * 6, [0.95] * 6]),
                  gait_intact=np.array([0.1, 0.1]), gait_damages=np.array([0, 1]), evolved={"optimizer": "test"})
    return bmap, worst, write_priors_file(ps, tmp_path / "specialists.npz")


def test_ite_searches_a_prior_sets_specialists_beside_the_maps_elites(tmp_path):
    """The specialists are candidates at their descriptors with their own scores as priors: the mean repertoire
    rates the first (5 m with FR shortened) above every elite, so the first trial plays its gait and records
    the damage it was evolved on; leaving FR's damage out leaves its specialist out too."""
    from gaitlab.engine.scenarios import get_scenario
    from gaitlab.optimizers.ite import IntelligentTrialAndError
    from gaitlab.optimizers.priors import load_priors

    bmap, worst, path = _with_specialists(tmp_path)
    ps = load_priors(path)
    assert ps.n_gaits == 2 and ps.objectives.shape == (2, 12) and ps.evolved == {"optimizer": "test"}
    assert np.array_equal(ps.gaits, bmap.solutions[worst]) and np.array_equal(ps.gait_damages, [0, 1])
    n = bmap.size
    ite = IntelligentTrialAndError(_space(bmap), {"map": MUJOCO_MAP, "priors": str(path), "first_prior": "mean"})
    assert np.array_equal(ite._rows, np.r_[np.arange(n), n, n + 1])
    d = bmap.duration  # the repertoires are speeds [m/s]: shortened FR, then ML, at the two specialists
    assert np.allclose(ite._priors[2:, n:], np.array([[5.0, 0.2], [0.5, 4.0]]) / d)
    assert np.allclose(ite._priors[0, n:], 0.1 / d)  # their intact scores
    params = ite.ask()
    assert np.array_equal(params[0], bmap.solutions[worst[0]])
    rec = ite.generation_metrics()
    assert rec["specialist"] == "shortened:FR" and rec["descriptor"] == [0.05] * 6
    assert 0 <= rec["cell"] < bmap.cells
    ite.tell(params, np.array([4.8]))
    assert ite.prior_labels[ite.prior_choice] == "shortened:FR"  # the repertoire that predicted 5 m explains 4.8 m
    # leave-one-out: a run that has lost FR drops FR's repertoire and the specialist evolved on it
    loo = IntelligentTrialAndError(_space(bmap), {"map": MUJOCO_MAP, "priors": str(path), "leave_out": True,
                                                  "first_prior": "mean"})
    loo.leave_out(tuple(dict(s) for s in get_scenario("shortened:FR").defects))
    assert loo.prior_labels == ("intact", "mean", "shortened:ML") and np.array_equal(loo._rows, np.r_[np.arange(n), n + 1])
    params = loo.ask()  # ML's specialist, now the candidate after the elites: its trial lands on it
    assert np.array_equal(params[0], bmap.solutions[worst[1]]) and loo.generation_metrics()["specialist"] == "shortened:ML"
    loo.tell(params, np.array([3.9]))
    assert loo.predict()[0][-1] == pytest.approx(3.9, abs=0.05) and loo.prior_labels[loo.prior_choice] == "shortened:ML"

    # a specialist of ML whose search ran on FR (an image, say) goes with FR too
    from gaitlab.optimizers.priors import PriorSet
    from gaitlab.studies.priors import write_priors_file

    both = write_priors_file(PriorSet(**{**{f: getattr(ps, f) for f in (
        "rows", "objectives", "labels", "damages", "map_digest", "gaits", "gait_measures", "gait_intact",
        "gait_damages")}, "gait_sources": np.array([0, 0])}), tmp_path / "sources.npz")
    loo = IntelligentTrialAndError(_space(bmap), {"map": MUJOCO_MAP, "priors": str(both), "leave_out": True})
    assert np.array_equal(loo._rows, np.r_[np.arange(n), n, n + 1])
    loo.leave_out(tuple(dict(s) for s in get_scenario("shortened:FR").defects))
    assert np.array_equal(loo._rows, np.arange(n))


def test_the_mixture_weighs_each_repertoire_by_its_posterior_probability(tmp_path):
    """``mixture=true``: before a trial the prediction is the first repertoire's, as without; after one, every
    repertoire's GP weighted by the softmax of its log marginal likelihood (mean and standard deviation of the
    mixture); FR's specialist walking 4.9 m makes FR's repertoire the likeliest."""
    from gaitlab.optimizers.ite import IntelligentTrialAndError

    bmap, worst, path = _with_specialists(tmp_path)
    conf = {"map": MUJOCO_MAP, "priors": str(path), "first_prior": "mean", "retry": False}
    mix = IntelligentTrialAndError(_space(bmap), {**conf, "mixture": True})
    one = IntelligentTrialAndError(_space(bmap), conf)
    assert all(np.array_equal(a, b) for a, b in zip(mix.predict(), one.predict()))
    assert np.array_equal(mix.weights(), [0, 1, 0, 0])
    for ite in (mix, one):
        ite.tell(ite.ask(), np.array([4.9]))
    w = mix.weights()
    ll = np.array([mix._gp(k).log_likelihood() for k in range(4)])
    assert w.sum() == pytest.approx(1) and np.allclose(w, np.exp(ll - ll.max()) / np.exp(ll - ll.max()).sum())
    assert int(np.argmax(w)) == mix.prior_choice == 2 and mix.prior_labels[2] == "shortened:FR"
    mean, std = mix.predict()
    preds = [mix._gp(k).predict() for k in range(4)]
    d = mix.trial_duration
    expect = sum(wk * m for wk, (m, _) in zip(w, preds))
    assert np.allclose(mean, expect * d)
    assert np.allclose(std ** 2, (sum(wk * (sd ** 2 + m ** 2) for wk, (m, sd) in zip(w, preds)) - expect ** 2) * d * d)
    assert w[2] == w.max() and w[2] < 0.5  # the likeliest, but with IT&E's kernel variance far from certain
    with pytest.raises(ValueError):
        IntelligentTrialAndError(_space(bmap), {**conf, "mixture": "often"})


def test_the_trials_descriptors_pick_the_repertoire_their_scores_cannot(tmp_path):
    """``descriptor_sd``: FR's and ML's repertoires give every elite the same score (the GPs' likelihoods tie, and
    the scores alone pick FR, the first), but not the same descriptor (each foot's duty factor 0.2 under FR
    shortened, 0.8 under ML): a first trial whose feet touched 80 % of the time makes ML's the likeliest, by its
    Gaussian log-likelihood; a checkpoint keeps the descriptors; a prior set without them is refused."""
    import dataclasses

    from gaitlab.optimizers.ite import IntelligentTrialAndError
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.studies.priors import write_priors_file

    bmap, _, path = _with_specialists(tmp_path)
    ps = load_priors(path)
    desc = np.stack([np.full((12, 6), 0.2), np.full((12, 6), 0.8)])
    with_desc = write_priors_file(dataclasses.replace(ps, damaged_measures=desc), tmp_path / "desc.npz")
    assert np.array_equal(load_priors(with_desc).damaged_measures, desc)
    conf = {"map": MUJOCO_MAP, "priors": str(with_desc), "retry": False}
    plain = IntelligentTrialAndError(_space(bmap), conf)
    seen = IntelligentTrialAndError(_space(bmap), {**conf, "descriptor_sd": 0.1})
    assert IntelligentTrialAndError.required_measures({**conf, "descriptor_sd": 0.1}) == (bmap.measure,)
    assert IntelligentTrialAndError.required_measures(conf) == ()
    observed = np.full((1, 6), 0.75)
    for ite in (plain, seen):
        ite.tell(ite.ask(), np.array([0.05]), observed, {"measure_columns": {bmap.measure: (0, 6)}})
    gp_ll = np.array([seen._gp(k).log_likelihood() for k in range(4)])
    assert gp_ll[2] == gp_ll[3] and plain.prior_labels[plain.prior_choice] == "shortened:FR"
    assert seen.prior_labels[seen.prior_choice] == "shortened:ML"
    row = seen.tested[0]
    intact = bmap.measures[row]
    mean = np.mean([intact, desc[0, 0], desc[1, 0]], axis=0)
    expect = gp_ll - 0.5 * np.array([((p - 0.75) ** 2).sum() for p in (intact, mean, desc[0, 0], desc[1, 0])]) / 0.01
    assert np.allclose(seen._log_likelihoods(), expect)
    again = IntelligentTrialAndError(_space(bmap), {**conf, "descriptor_sd": 0.1})
    again.load_state_dict(seen.state_dict())
    assert again.observed == [[0.75] * 6] and np.allclose(again._log_likelihoods(), expect)
    with pytest.raises(ConfigError, match="has none .add them with 'gaitlab priors descriptors'"):
        IntelligentTrialAndError(_space(bmap), {"map": MUJOCO_MAP, "priors": str(path), "descriptor_sd": 0.1})
    with pytest.raises(ValueError, match="descriptor_sd must be >= 0"):
        IntelligentTrialAndError(_space(bmap), {**conf, "descriptor_sd": -1})


def test_a_prior_set_whose_specialists_do_not_fit_the_map_is_refused(tmp_path):
    from gaitlab.optimizers.priors import PriorSet

    bmap = load_map(MUJOCO_MAP)
    with pytest.raises(ValueError, match="inconsistent prior set: 1 specialists"):
        PriorSet(rows=np.arange(3), objectives=np.zeros((1, 4)), labels=("a",), damages=((),),
                 map_digest=bmap.digest(), gaits=np.zeros((1, 91)), gait_measures=np.zeros((1, 6)),
                 gait_intact=np.zeros(1), gait_damages=np.array([1]))
    with pytest.raises(ValueError, match="inconsistent prior set: rows"):
        PriorSet(rows=np.arange(3), objectives=np.zeros((1, 3)), labels=("a",), damages=((),),
                 map_digest=bmap.digest(), gaits=np.zeros((1, 91)), gait_measures=np.zeros((1, 6)),
                 gait_intact=np.zeros(1), gait_damages=np.array([0]))


@pytest.mark.slow  # two searches of 12 episodes on MuJoCo at 1 ms, and their scoring
def test_priors_evolve_adds_a_specialist_per_training_damage_that_walks_at_least_as_far_as_its_seeds(tmp_path):
    """``gaitlab priors evolve --mirror``: one map-ga search per training damage from the prior set's best elites
    there; the specialist, scored again under its damage, walks exactly what its search measured, and no less
    than the best elite it started from; its mirror image walks as far under the mirror damage (FR and FL
    shortened: the model is left-right symmetric). Started again on the same work folder, the build reads the
    searches back and plays no episode of a search again."""
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.studies.priors import build_priors, training_damages, write_priors_file

    bmap = load_map(MUJOCO_MAP)
    ps = build_priors(bmap, training_damages(["shortened:FR", "shortened:FL"]), top=8)
    src = write_priors_file(ps, tmp_path / "priors.npz")
    args = ("priors", "evolve", src, "--map", MUJOCO_MAP, "--generations", 2, "--top", 4, "--pop", 4, "--mirror",
            "--work", tmp_path / "work")
    proc = gaitlab(*args, "--out", tmp_path / "evolved.npz")
    assert proc.returncode == 0, proc.stderr
    ev = load_priors(tmp_path / "evolved.npz")
    assert ev.n_gaits == 4 and ev.objectives.shape == (2, 12)
    assert ev.gait_damages.tolist() == [0, 1, 1, 0] and ev.gait_sources.tolist() == [0, 1, 0, 1]
    assert np.array_equal(ev.objectives[:, :8], ps.objectives)  # the elites' scores are the prior set's
    assert ev.damaged_measures.shape == (2, 12, 6) and np.array_equal(ev.damaged_measures[:, :8], ps.damaged_measures)
    assert ev.evolved["generations"] == 2 and ev.evolved["mirror"] is True and ev.versions.get("mujoco")
    for k, label in enumerate(ps.labels):
        folder = tmp_path / "work" / label.replace(":", "_")
        best = max(json.loads(line)["best_so_far"] for line in (folder / "metrics.jsonl").read_text().splitlines())
        assert ev.objectives[k, 8 + k] == pytest.approx(best, abs=1e-9), label
        assert best >= np.sort(ps.objectives[k])[-1] - 1e-9
        assert f"{label}" in proc.stdout
        image = 10 + k  # the image of damage k's specialist, a specialist of the other damage
        assert ev.objectives[1 - k, image] == pytest.approx(best, rel=0.02), (label, ev.objectives[:, image], best)
    assert "image of shortened:FR's" in proc.stdout
    assert np.isfinite(ev.gait_measures).all() and ((ev.gait_measures >= 0) & (ev.gait_measures <= 1)).all()
    played = [(tmp_path / "work" / lab.replace(":", "_") / "evaluations.jsonl").read_text() for lab in ps.labels]
    again = gaitlab(*args, "--out", tmp_path / "again.npz")
    assert again.returncode == 0, again.stderr
    assert [(tmp_path / "work" / lab.replace(":", "_") / "evaluations.jsonl").read_text() for lab in ps.labels] == played
    assert np.array_equal(load_priors(tmp_path / "again.npz").gaits, ev.gaits)
    # a prior set that has specialists already is refused in one line
    twice = gaitlab("priors", "evolve", tmp_path / "evolved.npz", "--map", MUJOCO_MAP, "--work", tmp_path / "w2",
                    "--out", tmp_path / "twice.npz")
    assert twice.returncode != 0 and "already holds 4 specialists" in twice.stderr
    assert len(twice.stderr.strip().splitlines()) == 1
    # the same work folder for another prior set (other elites under the damage) is refused
    with pytest.raises(ConfigError, match="the work folder was made for another prior set"):
        import dataclasses

        from gaitlab.studies.specialists import evolve_specialists

        other = dataclasses.replace(ps, objectives=-ps.objectives)  # its best 4 under FR: the 4 others
        evolve_specialists(bmap, other, tmp_path / "work", generations=2, top=4, pop=4)
    with pytest.raises(ConfigError, match="top a multiple of pop"):
        from gaitlab.studies.specialists import evolve_specialists

        evolve_specialists(bmap, ps, tmp_path / "w3", generations=1, top=6, pop=4)


@pytest.mark.slow  # a search of 8 episodes on MuJoCo at 1 ms and PyBullet, and its scoring on each
def test_specialists_evolved_on_two_engines_score_their_worst(tmp_path):
    """``--backend mujoco@fine,pybullet``: the search runs on both engines, and the specialist's score under
    its damage is the worse of its two scores there, each engine on its own; a work folder whose search ran
    on other engines is refused. ``--score-backend``: the search on the prior set's engine, the score on both."""
    import dataclasses

    from gaitlab.engine.registry import get_registry
    from gaitlab.optimizers.priors import load_priors
    from gaitlab.runs.build import build_components
    from gaitlab.runs.config import RunConfig
    from gaitlab.runs.store import RunStore
    from gaitlab.studies.priors import build_priors, training_damages, write_priors_file

    bmap = load_map(MUJOCO_MAP)
    damages = training_damages(["shortened:FR"])
    src = write_priors_file(build_priors(bmap, damages, top=8), tmp_path / "priors.npz")
    args = ("priors", "evolve", src, "--map", MUJOCO_MAP, "--generations", 2, "--top", 4, "--pop", 4)
    proc = gaitlab(*args, "--backend", "mujoco@fine,pybullet", "--work", tmp_path / "work", "--out", tmp_path / "e.npz")
    assert proc.returncode == 0, proc.stderr
    ev = load_priors(tmp_path / "e.npz")
    assert ev.evolved["backend"] == "mujoco@fine,pybullet" and ev.n_gaits == 1
    cfg = RunConfig.from_dict(RunStore(tmp_path / "work" / "shortened_FR").read_config())
    assert (cfg.backend, cfg.aggregate) == ("mujoco@fine,pybullet", "min")
    base = RunConfig(controller=bmap.controller, controller_config=dict(bmap.controller_config), robot=bmap.robot,
                     duration=bmap.duration, control_dt=bmap.control_dt, defects=tuple(dict(d) for d in damages[0][1]))

    def each(gaits):
        out = []
        for engine, fidelity in (("mujoco", "fine"), ("pybullet", "reference")):
            comps = build_components(dataclasses.replace(base, backend=engine, fidelity=fidelity), get_registry())
            try:
                out.append(float(comps.evaluator(gaits, with_rollout=False).scores[0]))
            finally:
                comps.close()
        return out

    both = each(ev.gaits)
    assert ev.objectives[0, -1] == pytest.approx(min(both), abs=1e-9) and both[0] != pytest.approx(both[1], abs=1e-3)
    again = gaitlab(*args, "--work", tmp_path / "work", "--out", tmp_path / "again.npz")  # on the prior set's engine
    assert again.returncode != 0 and "searched on mujoco@fine,pybullet (reference), not mujoco (fine)" in again.stderr
    # searched on the prior set's engine, scored on both: --score-backend
    proc = gaitlab(*args, "--score-backend", "mujoco@fine,pybullet", "--work", tmp_path / "w2", "--out", tmp_path / "s.npz")
    assert proc.returncode == 0, proc.stderr
    sc = load_priors(tmp_path / "s.npz")
    assert sc.evolved["backend"] == "mujoco@fine" and sc.evolved["score_backend"] == "mujoco@fine,pybullet"
    assert RunConfig.from_dict(RunStore(tmp_path / "w2" / "shortened_FR").read_config()).backend == "mujoco"
    assert sc.objectives[0, -1] == pytest.approx(min(each(sc.gaits)), abs=1e-9)


@pytest.mark.parametrize(("kind", "touch"), [("lifted", 0.5), ("raised", 0.05)])
def test_the_shipped_held_up_sets_hold_the_default_maps_elites_and_a_specialist_and_its_image_per_held_leg(kind, touch):
    """``hexapod-sincos-grown-lifted`` / ``-raised``: the default map's best 1,000 elites under the 16
    ``prior-training-lifted`` / ``-raised`` damages (legs held up by seized servos, MuJoCo at 1 ms) with their
    duty factors there, and two specialists a damage; a lifted leg's foot barely touches the floor (median duty
    factors 0-0.02 against 0.33-0.38 intact, 0 for a raised one), and the lifted legs' specialists lean on it
    (up to 24 % of the time, on FR+MR and ML+FL) where the raised legs' specialists never touch the floor with it."""
    from gaitlab.defects.scenarios import LEG_NAMES
    from gaitlab.engine.scenarios import expand
    from gaitlab.optimizers.priors import load_priors

    ps, bmap = load_priors(f"hexapod-sincos-grown-{kind}"), load_map(None)
    family = expand(f"prior-training-{kind}")
    assert list(ps.labels) == [s.name for s in family] and ps.backend == "mujoco@fine"
    assert ps.damages == tuple(tuple(dict(d) for d in s.defects) for s in family)
    assert np.array_equal(ps.rows, np.argsort(-bmap.objectives, kind="stable")[:1000])
    assert ps.n_gaits == 32 and np.bincount(ps.gait_damages).tolist() == [2] * 16
    assert ps.damaged_measures.shape == (16, 1032, 6) and ps.evolved["mirror"] is True
    # the first six hold up one leg each, FR to FL, in the order of the robot's legs and of its duty factors
    assert [label.split(":")[1] for label in ps.labels[:6]] == ["FR", "MR", "RR", "RL", "ML", "FL"]
    for k, label in enumerate(ps.labels[:6]):
        assert np.median(ps.damaged_measures[k, :1000, k]) < touch * np.median(bmap.measures[ps.rows, k]), label
    legs = [[LEG_NAMES.index(n) for n in label.split(":")[1].split("+")] for label in ps.labels]
    own = [ps.damaged_measures[k, 1000 + i, legs[k]] for i, k in enumerate(ps.gait_damages)]  # (32,) of (1-2,)
    assert (max(float(d.max()) for d in own) > 0.1) == (kind == "lifted")


def test_the_shipped_specialists_are_the_mirrored_priors_with_a_specialist_and_its_image_per_damage():
    """``hexapod-sincos-grown-specialists``: the mirrored prior set (16 shortened-leg damages) with, per damage,
    the specialist its search found (at least as far as the map's best elite there, which the search started
    from) and the image of its mirror damage's specialist (within 10 % of that one: the model is symmetric, the
    contacts amplify rounding)."""
    from collections import Counter

    from gaitlab.optimizers.priors import load_priors

    ps, base, bmap = load_priors("hexapod-sincos-grown-specialists"), load_priors("hexapod-sincos-grown-mirrored"), load_map(None)
    assert ps.map_digest == bmap.digest() and ps.labels == base.labels and ps.damages == base.damages
    assert np.array_equal(ps.rows, base.rows) and np.array_equal(ps.objectives[:, :len(ps.rows)], base.objectives)
    k, m = len(ps.labels), len(ps.rows)
    assert ps.n_gaits == 2 * k and set(Counter(ps.gait_damages.tolist()).values()) == {2}
    # the K searches' specialists, then the K images, the image of damage j's specialist a specialist of j's image
    assert ps.gait_damages[:k].tolist() == ps.gait_sources[:k].tolist() == list(range(k))
    assert ps.gait_sources[k:].tolist() == list(range(k))
    for e, (d, src) in enumerate(zip(ps.gait_damages, ps.gait_sources)):
        if e < k:
            assert ps.objectives[d, m + e] >= ps.objectives[d, :m].max() - 1e-9, ps.labels[d]
        else:
            assert ps.objectives[d, m + e] == pytest.approx(ps.objectives[src, m + src], rel=0.1), (ps.labels[d], ps.labels[src])
    assert ps.evolved["mirror"] is True and ps.evolved["generations"] == 150 and ps.versions.get("mujoco")
    assert np.isfinite(ps.gait_intact).all() and (ps.gait_intact <= bmap.objectives.max() + 1e-9).all()

