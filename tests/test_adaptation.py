"""Damage recovery: behaviour measures, a small MAP-Elites map built on MuJoCo, IT&E on it, map files.

Small budgets (a few hundred 2 s episodes): what is checked is that each piece does its job on the real
engine; the recovery numbers themselves come from ``gaitlab bench adapt`` (docs/benchmarks.md).
"""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from gaitlab.api.errors import ConfigError
from gaitlab.api.optimizer import Optimizer
from gaitlab.optimizers.gp import MapPriorGP, matern52
from gaitlab.optimizers.maps import load_map, prune_map_file
from gaitlab.runs.build import build_components
from gaitlab.runs.config import RunConfig
from gaitlab.runs.lifecycle import resume_run, start_run
from gaitlab.runs.store import RunStore

SHARED = {"shared_frequency": True}
MAP_CFG = RunConfig(optimizer="map-elites", optimizer_config={"batch_size": 48, "bins": 3},
                    controller_config=SHARED, duration=2.0, generations=4, seed=0, executor="threads")


@pytest.fixture(scope="module")
def small_map(tmp_path_factory):
    """A map-elites run of 4 x 48 two-second episodes on MuJoCo (about 190 evaluations)."""
    pytest.importorskip("ribs")
    path = tmp_path_factory.mktemp("map") / "run"
    start_run(MAP_CFG, out=path)
    return path


# ------------------------------------------------------------------------------------ the GP
def test_matern52_by_hand():
    # k(r) = (1 + sqrt5 r/l + 5 r^2 / (3 l^2)) exp(-sqrt5 r / l); r = 1, l = 1: 4.9027347 * 0.1068780 = 0.5239941
    k = matern52(np.array([[0.0, 0.0]]), np.array([[0.6, 0.8]]), length_scale=1.0)
    assert k[0, 0] == pytest.approx(0.5239941, abs=1e-6)
    assert matern52(np.zeros((1, 3)), np.zeros((1, 3)), 0.4, variance=2.0)[0, 0] == pytest.approx(2.0)


def test_gp_posterior_by_hand():
    # Two candidates one length scale apart, prior means 0.5 and 0.2, no noise; candidate 0 measures 1.5.
    gp = MapPriorGP(np.array([[0.0], [1.0]]), np.array([0.5, 0.2]), length_scale=1.0, variance=1.0, noise=0.0)
    mean, std = gp.predict()
    assert mean == pytest.approx([0.5, 0.2]) and std == pytest.approx([1.0, 1.0])
    gp.observe(0, 1.5)
    mean, std = gp.predict()
    k = 0.5239941  # k(1) from above; the residual +1.0 at candidate 0 moves candidate 1 by k * 1.0
    assert mean[0] == pytest.approx(1.5, abs=1e-6)
    assert mean[1] == pytest.approx(0.2 + k, abs=1e-6)
    assert std[0] == pytest.approx(0.0, abs=1e-5)
    assert std[1] == pytest.approx(math.sqrt(1 - k * k), abs=1e-6)


# ------------------------------------------------------------------------------- measures
def test_duty_factor_on_mujoco():
    from gaitlab.engine.registry import get_registry

    reg = get_registry()
    for scenario, removed in (("intact", None), ("S1", 0)):
        cfg = RunConfig(scenario=scenario, duration=3.0, measures=("duty-factor", "final-position", "heading",
                                                                   "body-height"))
        comps = build_components(cfg, reg)
        try:
            tripod = comps.controller.preset("tripod")
            res = comps.evaluator(np.stack([tripod, tripod]))
        finally:
            comps.close()
        assert res.measures.shape == (2, 6 + 2 + 1 + 1)
        assert comps.evaluator.measure_labels[:2] == ("duty.FR", "duty.MR")
        duty = res.measures[0, :6]
        present = [i for i in range(6) if i != removed]
        lowest = 0.2 if removed is None else 0.05  # on five legs the tripod rocks: some legs touch less
        assert np.all((duty[present] > lowest) & (duty[present] < 0.95)), duty  # every leg steps
        if removed is not None:
            assert duty[removed] == 0.0  # a removed leg never touches the floor
        final_x = res.measures[0, 6]
        assert final_x == pytest.approx(res.scores[0], abs=1e-9)  # distance = final x of the base
        assert 0.05 < res.measures[0, 9] < 0.3  # mean body height [m]


def test_body_clearance_by_hand():
    """Lowest torso corner and highest base from the base pose: upright, then rolled 30 degrees."""
    from gaitlab.api.types import Rollout
    from gaitlab.measures.basic import BodyClearance
    from gaitlab.robots.spec import hexapod

    robot = hexapod()  # torso 0.24 x 0.14 x 0.05 m
    a = math.radians(30.0)
    z = np.array([[0.13, 0.10, 0.20], [0.10, 0.10, 0.10]])
    quat = np.zeros((2, 3, 4))
    quat[0, :, 0] = 1.0
    quat[1, :] = [math.cos(a / 2), math.sin(a / 2), 0.0, 0.0]  # roll about x
    pos = np.zeros((2, 3, 3))
    pos[..., 2] = z
    zeros = np.zeros((2, 3, 18))
    ro = Rollout(t=np.array([0.01, 0.02, 0.03]), base_pos=pos, base_quat=quat, base_start=pos[:, 0],
                 joint_pos=zeros, joint_vel=zeros, joint_torque=zeros, foot_pos=np.zeros((2, 3, 6, 3)),
                 foot_vel=np.zeros((2, 3, 6, 3)), foot_contact=np.zeros((2, 3, 6), bool),
                 unstable=np.zeros(2, bool))
    m = BodyClearance(robot)
    got = m(ro)
    assert m.labels == ("clearance.min", "height.max") and got.shape == (2, 2)
    assert got[0] == pytest.approx([0.10 - 0.025, 0.20])
    assert got[1] == pytest.approx([0.10 - 0.07 * math.sin(a) - 0.025 * math.cos(a), 0.10])
    with pytest.raises(ConfigError, match="box torso"):
        from types import SimpleNamespace

        BodyClearance(SimpleNamespace(name="imported", body_size=None))  # an imported robot has no box torso


@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
def test_body_clearance_sees_a_torso_on_the_floor(backend):
    """Folded legs (femurs up 1 rad, feet out 1 rad) leave the torso on the floor: clearance about 0 on
    both engines; the tripod walks with the torso well clear of it."""
    if backend == "pybullet":
        pytest.importorskip("pybullet")
    from gaitlab.engine.registry import get_registry

    cfg = RunConfig(duration=2.0, backend=backend, measures=("body-clearance",))
    comps = build_components(cfg, get_registry())
    try:
        tripod = comps.controller.preset("tripod")
        names = comps.controller.space.names
        folded = np.zeros_like(tripod)
        for i, n in enumerate(names):
            if n.endswith("femur.G"):
                folded[i] = -1.0
            elif n.endswith("tibia.G"):
                folded[i] = 1.0
        res = comps.evaluator(np.stack([tripod, comps.controller.space.clip(folded)]))
    finally:
        comps.close()
    (walk_low, walk_high), (lying_low, _) = res.measures
    assert walk_low > 0.04 and walk_high < 0.3, res.measures
    assert -0.005 < lying_low <= 0.002, res.measures


class ToyMapElites(Optimizer):
    """The seam of issue 11: a MAP-Elites in a dozen lines against tell(params, scores, measures, info)."""

    name = "toy-map-elites"

    @classmethod
    def required_measures(cls, config=None):
        return ("duty-factor",)

    def __init__(self, space, config=None, rng=None, initial=None):
        super().__init__(space, config, rng=rng, initial=initial)
        self.cells: dict[tuple, tuple[float, np.ndarray]] = {}

    def _ask(self):
        if not self.cells:
            return self.space.sample(self.rng, 24)
        elites = [p for _, p in self.cells.values()]
        parents = np.array([elites[i] for i in self.rng.integers(len(elites), size=24)])
        return parents + 0.05 * (self.space.high - self.space.low) * self.rng.standard_normal(parents.shape)

    def _tell(self, params, scores, measures, info):
        for p, s, m, bad in zip(params, scores, measures, info["flipped"] | info["unstable"]):
            key = tuple(np.minimum((m * 3).astype(int), 2))
            if not bad and (key not in self.cells or s > self.cells[key][0]):
                self.cells[key] = (float(s), p.copy())


@pytest.mark.slow
def test_toy_map_elites_fills_an_archive_from_duty_factors(monkeypatch):
    from gaitlab.engine import registry as plugins

    real = plugins.Registry.get

    def get(self, kind, name):
        return ToyMapElites if (kind, name) == ("optimizer", "toy-map-elites") else real(self, kind, name)

    monkeypatch.setattr(plugins.Registry, "get", get)
    from gaitlab.engine.registry import get_registry
    from gaitlab.runs.build import make_optimizer

    cfg = RunConfig(optimizer="toy-map-elites", controller_config=SHARED, duration=2.0, executor="threads")
    reg = get_registry()
    comps = build_components(cfg, reg)
    try:
        assert [m.name for m in comps.evaluator.measures] == ["duty-factor"]
        opt = make_optimizer(cfg, reg, comps.controller)
        for _ in range(3):
            params = opt.ask()
            res = comps.evaluator(params)
            opt.tell(params, res.scores, res.measures, res.info(2.0))
    finally:
        comps.close()
    assert len(opt.cells) >= 8, sorted(opt.cells)


# ------------------------------------------------------------------------------ map-elites
@pytest.mark.slow
def test_map_elites_fills_cells_on_mujoco(small_map):
    bmap = load_map(small_map)
    assert bmap.size >= 10 and bmap.cells == 3 ** 6
    assert bmap.solutions.shape == (bmap.size, 91) and bmap.measures.shape == (bmap.size, 6)
    assert np.all((bmap.measures >= 0) & (bmap.measures <= 1))
    assert bmap.controller_config == SHARED and bmap.duration == 2.0
    cov = bmap.curves["coverage"]
    assert len(cov) == 4 and np.all(np.diff(cov) >= 0) and cov[-1] == pytest.approx(bmap.coverage)
    assert np.all(np.diff(bmap.curves["qd_score"]) >= 0)
    metrics = RunStore(small_map).read_metrics()
    assert [m["elites"] for m in metrics][-1] == bmap.size
    evals = RunStore(small_map).read_evaluations()
    assert len(evals) == 4 * 48 and len(evals[0]["measures"]) == 6
    # every elite is the best evaluation told in its cell
    best = max(e["score"] for e in evals if e["failure"] is None)
    assert bmap.objectives.max() == pytest.approx(best)


@pytest.mark.slow
def test_safe_map_elites_keeps_torso_draggers_and_jumpers_out(tmp_path):
    """safe=true: no elite of the map touched the floor with its torso or rose above max_height, and the
    episodes that did are counted, not lost (they stay in evaluations.jsonl)."""
    import dataclasses

    cfg = dataclasses.replace(MAP_CFG, generations=2, optimizer_config={"batch_size": 48, "bins": 3, "safe": True,
                                                                        "max_height": 0.2})
    start_run(cfg, out=tmp_path / "r")
    bmap = load_map(tmp_path / "r")
    evals = RunStore(tmp_path / "r").read_evaluations()
    assert len(evals[0]["measures"]) == 6 + 2  # duty factors, then body-clearance
    fine = [e for e in evals if e["failure"] is None]
    unsafe = [e for e in fine if e["measures"][6] <= 0.0 or e["measures"][7] > 0.2]
    assert 0 < len(unsafe) < len(fine)
    assert RunStore(tmp_path / "r").read_metrics()[-1]["kept_out"] == len(unsafe)
    by_params = {tuple(np.round(e["params"], 9)): e for e in fine}
    for sol in bmap.solutions:
        low, high = by_params[tuple(np.round(sol, 9))]["measures"][6:]
        assert low > 0.0 and high <= 0.2
    assert bmap.measures.shape[1] == 6  # the map is laid over the duty factors only
    from gaitlab.formats.artifacts import load_npz

    safety = load_npz(Path(bmap.source))["safety"]
    assert safety["max_height"] == 0.2 and safety["kept_out"] == len(unsafe)


@pytest.mark.slow  # imports ribs, which test_optimizers' contract of map-elites already does in the fast subset
def test_safe_map_elites_without_a_runs_columns_reads_the_last_two():
    """Told directly (no run, so no measure columns), measures come in required_measures' order: the duty
    factors, then body-clearance; a torso on the floor or a jump keeps the gait out."""
    from gaitlab.api.types import ParamSpace
    from gaitlab.optimizers.map_elites import MapElites

    assert MapElites.required_measures({"safe": True}) == ("duty-factor", "body-clearance")
    space = ParamSpace(("a",), np.zeros(1), np.ones(1), np.zeros(1), np.ones(1))
    opt = MapElites(space, {"batch_size": 3, "bins": 2, "safe": True}, rng=np.random.default_rng(0))
    params = opt.ask()
    duty = np.array([[0.1, 0.1], [0.1, 0.9], [0.9, 0.9]])
    clearance = np.array([[0.05, 0.2], [0.0, 0.2], [0.05, 0.31]])  # fine, torso on the floor, a jump
    opt.tell(params, np.array([1.0, 2.0, 3.0]), np.hstack([duty, clearance]))
    assert opt.elites()["objective"].tolist() == [1.0] and opt.kept_out == 2


@pytest.mark.slow
def test_map_elites_resumes_to_the_same_map(small_map, tmp_path):
    import dataclasses

    part = tmp_path / "part"
    start_run(dataclasses.replace(MAP_CFG, generations=2), out=part)
    resume_run(part, generations=4)
    a, b = load_map(small_map), load_map(part)
    assert np.array_equal(a.index, b.index) and np.array_equal(a.solutions, b.solutions)
    assert np.array_equal(a.objectives, b.objectives)
    assert len(RunStore(part).read_evaluations()) == 4 * 48


@pytest.mark.slow
def test_map_elites_seeded_from_a_map_replays_its_elites_first(small_map, tmp_path):
    """seed_map: the first generations re-score the seed map's elites (cell order, last batch topped up
    with random gaits) into a finer grid, then variation goes on; a resume refuses a changed seed map."""
    import dataclasses
    import shutil

    seed_file = tmp_path / "seed.npz"
    shutil.copy(small_map / "map.npz", seed_file)
    seed = load_map(seed_file)
    cfg = dataclasses.replace(MAP_CFG, optimizer_config={"batch_size": 40, "bins": 4, "seed_map": str(seed_file)},
                              generations=-(-seed.size // 40) + 1, seed=3)
    run = tmp_path / "seeded"
    start_run(cfg, out=run)
    evals = RunStore(run).read_evaluations()
    played = np.array([e["params"] for e in evals[: seed.size]])
    assert np.allclose(played, seed.solutions)
    # the seed's own scores come back: the same episode, the same physics
    scores = np.array([e["score"] for e in evals[: seed.size]])
    assert np.allclose(scores, seed.objectives)
    bmap = load_map(run)
    assert bmap.cells == 4 ** 6 and bmap.size >= seed.size // 2
    assert bmap.objectives.max() >= seed.objectives.max()
    # variation started after the seed: the last generation's gaits are children, not map rows
    last = np.array([e["params"] for e in evals[-40:]])
    assert not (last[:, None, :] == seed.solutions[None]).all(-1).any()
    with np.load(small_map / "map.npz") as z:  # the seed file rewritten in place after the checkpoint
        arrays = {k: z[k] for k in z.files if k != "objective"}
    np.savez(seed_file, **arrays, objective=seed.objectives + 1.0)
    with pytest.raises(Exception, match="seed map changed"):
        resume_run(run, generations=cfg.generations + 1)


# ------------------------------------------------------------------------------------- ite
def test_ite_improves_over_the_maps_best_prior_gait(tmp_path):
    from gaitlab.studies.adapt import map_run_config, score_params

    bmap = load_map(None)  # the shipped default map
    cfg = map_run_config(bmap, "S1", trials=6, optimizer_config={"alpha": 1.0})
    damaged_best_prior = score_params(cfg, bmap.solutions[bmap.best()])[0]
    result = start_run(cfg, out=tmp_path / "ite")
    metrics = RunStore(tmp_path / "ite").read_metrics()
    assert metrics[0]["cell"] == int(bmap.index[bmap.best()])  # the first trial is the map's best gait
    assert metrics[0]["best_score"] == pytest.approx(damaged_best_prior)
    assert result.best_score > damaged_best_prior, (result.best_score, damaged_best_prior)
    assert {"predicted", "descriptor", "measured", "max_predicted"} <= set(metrics[-1])


def test_spread_elites_picks_far_apart_walkers():
    from gaitlab.optimizers.map_ga import spread_elites

    rng = np.random.default_rng(0)
    measures = rng.random((300, 6))
    objectives = rng.normal(size=300)
    picks = spread_elites(measures, objectives, 20, np.random.default_rng(1))
    assert len(set(picks.tolist())) == 20
    assert (objectives[picks] >= np.median(objectives)).all()  # walkers only
    d = np.linalg.norm(measures[picks][:, None] - measures[picks][None], axis=2)
    spread = d[np.triu_indices(20, 1)].min()
    rand = rng.choice(np.flatnonzero(objectives >= np.median(objectives)), 20, replace=False)
    d_rand = np.linalg.norm(measures[rand][:, None] - measures[rand][None], axis=2)
    assert spread > d_rand[np.triu_indices(20, 1)].min()  # farther apart than a random draw


@pytest.mark.slow  # builds the small map (ribs)
def test_map_ga_screens_the_map_then_evolves_the_best(small_map, tmp_path):
    from gaitlab.studies.adapt import map_run_config

    bmap = load_map(small_map)
    cfg = map_run_config(bmap, "S1", 4, optimizer="map-ga", optimizer_config={"screen": 16, "pop_size": 8})
    start_run(cfg, out=tmp_path / "mg")
    rows = RunStore(tmp_path / "mg").read_evaluations()
    assert len(rows) == 32
    screened = np.array([r["params"] for r in rows[:16]])
    match = [np.flatnonzero(np.all(np.isclose(bmap.solutions, p), axis=1)) for p in screened]
    assert all(len(m) == 1 for m in match)  # the first two generations are map elites, each once
    assert len({int(m[0]) for m in match}) == 16
    top4 = np.argsort([-r["score"] for r in rows[:16]], kind="stable")[:4]
    parents = np.array([r["params"] for r in rows[16:20]])
    assert np.allclose(parents, screened[top4])  # the GA starts from the best screened gaits


def test_map_ga_without_rescoring_keeps_the_best_seen():
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.optimizers.map_ga import MapSeededGA
    from gaitlab.optimizers.maps import default_map_path
    from gaitlab.robots import hexapod

    small_map = default_map_path()
    bmap = load_map(small_map)
    space = SinCosController(hexapod(), bmap.controller_config).space
    with pytest.raises(ConfigError, match="tmax_jitter"):
        MapSeededGA(space, {"map": str(small_map), "screen": 8, "rescore": False}, rng=np.random.default_rng(0))
    opt = MapSeededGA(space, {"map": str(small_map), "screen": 8, "rescore": False, "tmax_jitter": False}, rng=np.random.default_rng(0))
    score = lambda x: -np.abs(x - space.low).sum(axis=1)  # noqa: E731  any deterministic score
    screened = opt.ask()
    opt.tell(screened, score(screened))
    seen = [(screened, score(screened))]
    for _ in range(3):
        children = opt.ask()
        assert len(children) == 8 and not any(np.all(np.isclose(screened, c), axis=1).any() for c in children)
        opt.tell(children, score(children))
        seen.append((children, score(children)))
    all_scores = np.concatenate([s for _, s in seen])
    assert np.allclose(np.sort(opt.scores)[::-1], np.sort(all_scores)[::-1][:8])  # the 8 best seen survive


@pytest.mark.slow  # builds the small map (ribs)
def test_plot_map(small_map, tmp_path):
    pytest.importorskip("matplotlib")
    from gaitlab.cli import cli

    r = CliRunner().invoke(cli, ["plot", "map", str(small_map), "--out", str(tmp_path / "map.png")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "map.png").stat().st_size > 5000


@pytest.mark.slow
def test_adapt_cli_and_bench(small_map, tmp_path):
    from gaitlab.cli import cli

    r = CliRunner().invoke(cli, ["adapt", "--scenario", "S1", "--map", str(small_map), "--trials", "3",
                                 "--out", str(tmp_path / "a"), "--gait-out", str(tmp_path / "g.json")])
    assert r.exit_code == 0, r.output
    assert "trial   1" in r.output and "predicted" in r.output and f"gait copied to {tmp_path / 'g.json'}" in r.output
    gait = json.loads((tmp_path / "g.json").read_text())
    assert gait["controller"] == {"name": "sincos", "config": SHARED}
    r = CliRunner().invoke(cli, ["bench", "adapt", "--scenarios", "S1", "--optimizers", "ite,random:pop_size=2",
                                 "--seeds", "2", "--budget", "2", "--map", str(small_map), "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    rows = {row["optimizer"]: row for row in summary["rows"]}
    assert set(rows) == {"ite", "random:pop_size=2"}
    assert rows["ite"]["reference"] == "intact_map_best" and rows["random:pop_size=2"]["reference"] == "intact_tripod"
    assert all(len(s["curve"]) <= 2 for row in rows.values() for s in row["per_seed"])
    for s in rows["ite"]["per_seed"]:  # trials played: the generations the run recorded
        lines = (tmp_path / "b" / "runs" / "S1" / f"ite-s{s['seed']}" / "metrics.jsonl").read_text().splitlines()
        assert s["played"] == len(lines) <= 2
    assert all(s["played"] == 2 for s in rows["random:pop_size=2"]["per_seed"])
    assert (tmp_path / "b" / "curves.png").stat().st_size > 1000
    assert "| S1 | ite |" in (tmp_path / "b" / "summary.md").read_text()


# ------------------------------------------------------------------------------- map files
class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "pwned"))


def test_map_files_load_without_pickle(tmp_path):
    marker = tmp_path / "marker"
    bad = tmp_path / "evil.npz"
    with open(bad, "wb") as f:
        np.savez(f, solution=np.array([_Payload(str(marker))], dtype=object), objective=np.zeros(1))
    with pytest.raises(ConfigError, match="pickle"):
        load_map(bad)
    assert not marker.exists()
    (tmp_path / "junk.npz").write_bytes(pickle.dumps({"a": 1}))
    with pytest.raises(ConfigError):
        load_map(tmp_path / "junk.npz")
    with pytest.raises(ConfigError, match="does not exist"):
        load_map(tmp_path / "none.npz")


@pytest.mark.slow  # builds the small map (ribs)
def test_a_pruned_map_keeps_its_good_elites_byte_for_byte(small_map, tmp_path):
    full = load_map(small_map)
    threshold = float(np.median(full.objectives))
    kept, total = prune_map_file(small_map, tmp_path / "pruned.npz", threshold)
    part = load_map(tmp_path / "pruned.npz")
    keep = full.objectives >= threshold
    assert (kept, total) == (int(keep.sum()), full.size) and 0 < kept < total
    for a, b in ((part.solutions, full.solutions[keep]), (part.objectives, full.objectives[keep]),
                 (part.measures, full.measures[keep]), (part.index, full.index[keep])):
        assert np.array_equal(a, b)
    assert part.best() == int(np.flatnonzero(keep).tolist().index(full.best()))
    assert (part.bins, part.duration, part.controller_config) == (full.bins, full.duration, full.controller_config)
    with np.load(tmp_path / "pruned.npz", allow_pickle=False) as z:
        meta = json.loads(bytes(z["__meta__"]).decode())
    assert meta["pruned"] == part.pruned == {"min_objective": threshold, "kept": kept, "of": total,
                                           "source_digest": full.digest()}
    assert full.pruned == {}
    with pytest.raises(ConfigError, match="no elite"):
        prune_map_file(small_map, tmp_path / "none.npz", full.objectives.max() + 1.0)


def test_a_subset_map_keeps_the_elites_of_its_rows_byte_for_byte(tmp_path):
    from gaitlab.optimizers.maps import subset_map_file

    full = load_map(None)
    rows = [full.best(), 7, 3, 7]
    assert subset_map_file(full.source, tmp_path / "sub.npz", rows) == 3
    part = load_map(tmp_path / "sub.npz")
    keep = np.array(sorted({full.best(), 3, 7}))
    for a, b in ((part.solutions, full.solutions[keep]), (part.objectives, full.objectives[keep]),
                 (part.measures, full.measures[keep]), (part.index, full.index[keep])):
        assert np.array_equal(a, b)
    assert part.pruned == {"rows": keep.tolist(), "kept": 3, "of": full.size, "source_digest": full.digest()}
    with pytest.raises(ConfigError, match="within 0"):
        subset_map_file(full.source, tmp_path / "bad.npz", [full.size])
    with pytest.raises(ConfigError, match="within 0"):
        subset_map_file(full.source, tmp_path / "bad.npz", [])


@pytest.mark.slow  # builds the small map (ribs)
def test_merged_maps_hold_every_elite_of_each(small_map, tmp_path):
    from gaitlab.optimizers.maps import merge_map_files

    part = tmp_path / "part.npz"
    bmap = load_map(small_map)
    prune_map_file(small_map, part, float(np.median(bmap.objectives)))
    n = merge_map_files([small_map, part], tmp_path / "union.npz")
    union, half = load_map(tmp_path / "union.npz"), load_map(part)
    assert n == union.size == bmap.size + half.size
    assert np.array_equal(union.solutions, np.concatenate([bmap.solutions, half.solutions]))
    assert np.array_equal(union.index[bmap.size:], half.index)  # a cell may hold one elite per source
    assert union.controller_config == bmap.controller_config and union.duration == bmap.duration
    from gaitlab.formats.artifacts import load_npz

    assert load_npz(tmp_path / "union.npz")["merged"]["digests"] == [bmap.digest(), half.digest()]
    merge_map_files([part, small_map], tmp_path / "union2.npz")  # the first source's pruning is not the union's
    assert "pruned" in load_npz(part) and "pruned" not in load_npz(tmp_path / "union2.npz")
    with pytest.raises(ConfigError, match="duration differ"):
        merge_map_files([small_map, "hexapod-sincos-duty"], tmp_path / "no.npz")  # 2 s against 5 s episodes
    with pytest.raises(ConfigError, match="two maps"):
        merge_map_files([small_map], tmp_path / "no.npz")


@pytest.mark.slow  # builds the small map (ribs)
def test_a_merge_can_keep_each_cells_best_elite(small_map, tmp_path):
    from gaitlab.formats.artifacts import dump_npz, load_npz
    from gaitlab.optimizers.maps import merge_map_files

    bmap = load_map(small_map)
    raw = dict(load_npz(bmap.source))
    better = np.arange(bmap.size) % 2 == 0  # every other elite of a second map scores 1 m more
    raw["objective"] = np.asarray(raw["objective"]) + np.where(better, 1.0, -1.0)
    raw["solution"] = np.asarray(raw["solution"]) * 0.5
    (tmp_path / "other.npz").write_bytes(dump_npz(raw, compress=True))
    n = merge_map_files([small_map, tmp_path / "other.npz"], tmp_path / "best.npz", best_per_cell=True)
    best = load_map(tmp_path / "best.npz")
    assert n == best.size == len(np.unique(bmap.index))  # one elite a cell, the cells of both
    assert np.all(np.diff(best.index) > 0)
    for i, cell in enumerate(best.index):
        j = np.flatnonzero(bmap.index == cell)[0]
        from_other = better[j]
        assert best.objectives[i] == bmap.objectives[j] + (1.0 if from_other else 0.0)
        assert np.array_equal(best.solutions[i], bmap.solutions[j] * (0.5 if from_other else 1.0))
    assert load_npz(tmp_path / "best.npz")["merged"]["best_per_cell"] is True


def test_maps_whose_engine_scores_combine_otherwise_are_not_merged(tmp_path):
    from gaitlab.formats.artifacts import dump_npz, load_npz
    from gaitlab.optimizers.maps import merge_map_files

    raw = dict(load_npz(load_map("hexapod-sincos-honest").source))
    assert raw["run"]["aggregate"] == "min"
    raw["run"] = {**raw["run"], "aggregate": "mean"}  # the same engines, each gait at its mean score
    (tmp_path / "mean.npz").write_bytes(dump_npz(raw, compress=True))
    with pytest.raises(ConfigError, match="combine the engines differently \\('mean' vs 'min'\\)"):
        merge_map_files(["hexapod-sincos-honest", tmp_path / "mean.npz"], tmp_path / "no.npz")


def test_the_shipped_maps_load():
    bmap = load_map()
    assert bmap.size > 0 and bmap.robot == "hexapod" and bmap.controller == "sincos"
    assert bmap.solutions.shape[1] == 91 and bmap.measures.shape[1] == 6
    square = load_map("hexapod-square-duty")  # Cully et al.'s controller: 36 genes in [0, 1]
    assert square.size > 0 and square.controller == "square" and square.solutions.shape[1] == 36
    assert square.measures.shape[1] == 6 and 0 <= square.solutions.min() and square.solutions.max() <= 1


def test_the_safe_map_obeys_its_rule_on_mujoco():
    """The best elites of hexapod-sincos-safe, replayed in its episode, keep the torso off the floor and the
    base below 0.3 m, and score what the map says."""
    from gaitlab.engine.registry import get_registry
    from gaitlab.formats.artifacts import load_npz

    safe = load_map("hexapod-sincos-safe")
    assert load_npz(safe.source)["safety"]["max_height"] == 0.3
    top = np.argsort(-safe.objectives)[:4]
    cfg = RunConfig(controller=safe.controller, controller_config=safe.controller_config, duration=safe.duration,
                    control_dt=safe.control_dt, measures=("body-clearance",), early_stop=True)
    comps = build_components(cfg, get_registry())
    try:
        res = comps.evaluator(safe.solutions[top], with_rollout=False)
    finally:
        comps.close()
    assert np.allclose(res.scores, safe.objectives[top], atol=1e-6)
    assert np.all(res.measures[:, 0] > 0.0) and np.all(res.measures[:, 1] <= 0.3), res.measures


def test_shipped_maps_load_by_name(tmp_path, monkeypatch):
    from gaitlab.optimizers.maps import DEFAULT_MAP, shipped_maps

    names = shipped_maps()
    assert DEFAULT_MAP[:-4] in names
    monkeypatch.chdir(tmp_path)  # a name is looked up among the shipped maps when no such file is here
    for name, path in names.items():
        assert load_map(name).source == str(path) == load_map(name + ".npz").source
    assert load_map(DEFAULT_MAP[:-4]).digest() == load_map().digest()
    with pytest.raises(ConfigError, match="shipped maps: .*hexapod-sincos-duty"):
        load_map("no-such-map")


# ------------------------------------------------------------------------------ statistics
def test_bench_statistics_by_hand(tmp_path):
    from gaitlab.studies.adapt import _median_evals, _seed_row, _to_budget, first_reaching, markdown_table

    curve, wall = _to_budget(np.array([0.2, 0.5, 0.95]), np.array([1.0, 2.0, 3.0]), budget=6)
    assert curve.tolist() == [0.2, 0.5, 0.95, 0.95, 0.95, 0.95] and wall[-1] == 3.0  # stopped early: best kept
    assert first_reaching(curve, 0.9) == 3 and first_reaching(curve, 1.0) is None
    refs = {"intact_tripod": 1.0, "damaged_tripod": 0.4, "intact_map_best": 2.0, "damaged_map_best": 0.5}
    row = _seed_row(curve, wall, refs, True, 0, played=3)
    assert row["reference"] == "intact_map_best" and row["share"] == pytest.approx(0.475)
    assert row["played"] == 3 and row["evaluations"] == 6
    assert row["evals_to_90"] is None and row["evals_to_90_tripod"] == 3 and row["wall_to_90"] is None
    # a seed that never reached the target counts as infinite: the median of (2, 4, never) is 4, of (2, never,
    # never) none
    assert _median_evals([2, 4, None], 10) == (4.0, 2)
    assert _median_evals([2, None, None], 10) == (None, 1)
    table = markdown_table([{"scenario": "S1", "optimizer": "ite", "duration": 5.0, "seeds": 3, **refs,
                             "reference": "intact_map_best", "median_share": 0.5, "median_share_tripod": 1.0,
                             "median_evals_to_90": None, "reached_90": 1, "median_evals_to_100": 2.5,
                             "reached_100": 2, "median_wall_to_90": None, "median_evals_to_100_tripod": 3.0,
                             "reached_100_tripod": 3, "median_played": 4.0, "median_evals_to_90_tripod": 2.0,
                             "reached_90_tripod": 3}])
    assert ("| S1 | ite | 5 | 3 | map best 2.000 | 0.500 (25 %) | 4 | 50 % | - (1/3) | 2.5 (2/3) | - | 100 % | "
            "2 (3/3) | 3 (3/3) |") in table


@pytest.mark.slow
def test_bench_refuses_a_folder_made_with_other_settings(small_map, tmp_path):
    from gaitlab.studies.adapt import run_bench

    bmap = load_map(small_map)
    summary = run_bench(["S1"], ["ite"], [0], 1, tmp_path, bmap)
    assert summary["fidelity"] == "reference"
    with pytest.raises(ConfigError, match="other settings"):
        run_bench(["S1"], ["ite"], [0], 1, tmp_path, bmap, noise=0.02)
    with pytest.raises(ConfigError, match="other settings"):  # the trials at another step
        run_bench(["S1"], ["ite"], [0], 1, tmp_path, bmap, fidelity="fine")
    fine = run_bench(["S1"], ["ite"], [0], 1, tmp_path / "fine", bmap, fidelity="fine")
    run = next((tmp_path / "fine" / "runs").glob("*/*/config.json"))
    assert fine["fidelity"] == "fine" and json.loads(run.read_text())["config"]["fidelity"] == "fine"
    # the references are played at the trials' step too (MuJoCo at 1 ms walks the tripod another distance)
    assert fine["rows"][0]["intact_tripod"] != summary["rows"][0]["intact_tripod"]


def test_map_elites_uses_its_own_measure_columns(tmp_path):
    import dataclasses

    cfg = dataclasses.replace(MAP_CFG, generations=1, optimizer_config={"batch_size": 8, "bins": 3},
                              measures=("heading",))
    start_run(cfg, out=tmp_path / "r")
    bmap = load_map(tmp_path / "r")
    assert bmap.measures.shape[1] == 6 and bmap.cells == 3 ** 6  # heading is recorded, not mapped
    assert bmap.curves["evaluations"].tolist() == [8]
    assert len(RunStore(tmp_path / "r").read_evaluations()[0]["measures"]) == 7


def test_payload_and_push_cannot_switch_mid_episode():
    from gaitlab.engine.damage import build_defects
    from gaitlab.engine.registry import get_registry
    from gaitlab.robots import hexapod

    for inner, why in (("defect=payload,mass=1.0", "structure"), ("defect=push,impulse=1.0", "already timed")):
        with pytest.raises(ConfigError, match=why):
            build_defects([f"fault-at:at=1,{inner}"], hexapod(), get_registry()).fault()


def test_a_shipped_map_is_named_by_its_name(tmp_path):
    from gaitlab.optimizers.maps import default_map_path, map_label

    shipped = default_map_path()
    assert map_label(shipped) == shipped.stem == "hexapod-sincos-grown"
    copy = tmp_path / shipped.name  # the same file name outside the package is a path, not the shipped map
    copy.write_bytes(shipped.read_bytes())
    assert map_label(copy) == str(copy)
