"""Honest maps: every elite scored on several engines and step sizes, keeping the worst (real engines).

A map built with ``--backend mujoco,pybullet --aggregate min`` (or with ``mujoco@fine`` / ``mujoco@draft``
entries: MuJoCo at a 1 ms / 5 ms step) holds elites whose score is their worst over those variants, and
records how its scores were made. Small budgets: 1 s episodes, a few hundred evaluations.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gaitlab.api.errors import ConfigError
from gaitlab.engine.multi import parse_backends, parse_engine_entries, run_variants, search_key
from gaitlab.engine.registry import get_registry
from gaitlab.optimizers.maps import load_map
from gaitlab.runs.build import run_backend_config, variant_config
from gaitlab.runs.config import RunConfig

#: The map the prior tests search: the one scored on MuJoCo alone, whose top elites the priors re-score.
MUJOCO_MAP = "hexapod-sincos-duty"

BUILD = ("run", "--optimizer", "map-elites", "--optimizer-opt", "bins=3", "--optimizer-opt", "batch_size=64",
         "--controller-opt", "shared_frequency=true", "--duration", "1", "--generations", "4", "--seed", "5",
         "--backend", "mujoco,pybullet", "--aggregate", "min", "--quiet")


def gaitlab(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "gaitlab", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def test_engine_entries_name_fidelity_profiles():
    assert parse_engine_entries("mujoco,mujoco@fine,pybullet") == (
        ("mujoco", "reference"), ("mujoco", "fine"), ("pybullet", "reference"))
    assert parse_backends("mujoco,mujoco@draft,pybullet") == ("mujoco", "pybullet")
    for bad in ("mujoco,mujoco", "mujoco@", "@fine", "mujoco,,pybullet", "mujoco@draft,mujoco@draft"):
        with pytest.raises(ConfigError):
            parse_engine_entries(bad)
    cfg = RunConfig(backend="mujoco,mujoco@fine,mujoco@draft", aggregate="min")
    variants = run_variants(cfg)
    assert [v.key for v in variants] == ["mujoco", "mujoco@fine", "mujoco@draft"]
    assert search_key(cfg) == "mujoco+mujoco@fine+mujoco@draft:min"
    steps = [run_backend_config(variant_config(cfg, v, 3), get_registry()).get("timestep") for v in variants]
    assert steps == [None, 0.001, 0.005]  # the reference keeps MuJoCo's own 2 ms default


def test_an_unknown_profile_in_an_entry_is_one_line(tmp_path):
    proc = gaitlab("run", "--backend", "mujoco,pybullet@fine", "--generations", 1, "--pop-size", 4, "--duration",
                   0.2, "--quiet", "--out", tmp_path / "r")
    assert proc.returncode == 2 and "no fidelity profile 'fine'" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def honest(tmp_path_factory):
    out = tmp_path_factory.mktemp("honest") / "map"
    proc = gaitlab(*BUILD, "--out", out)
    assert proc.returncode == 0, proc.stderr
    return out


def _variant_scores(run: Path) -> dict[bytes, dict]:
    rows = [json.loads(line) for line in (run / "evaluations.jsonl").read_text().splitlines()]
    return {np.asarray(r["params"], dtype=float).tobytes(): r for r in rows}


@pytest.mark.slow  # the honest build: 256 evaluations on both engines
def test_every_elite_scores_its_worst_engine(honest):
    bmap = load_map(honest)
    assert bmap.engines == ("mujoco", "pybullet") and bmap.aggregate == "min"
    assert bmap.versions["mujoco"] and bmap.versions["pybullet"]
    rows = _variant_scores(honest)
    assert len(rows) == 256 and bmap.size > 10
    gaps = []
    for sol, obj in zip(bmap.solutions, bmap.objectives):
        r = rows[sol.tobytes()]
        assert obj == min(r["scores"]["mujoco"], r["scores"]["pybullet"])
        gaps.append(abs(r["scores"]["mujoco"] - r["scores"]["pybullet"]))
    assert max(gaps) > 0  # the engines disagree somewhere: the minimum is not a copy of one of them


@pytest.mark.slow
def test_the_honest_map_feeds_ite_on_one_engine(honest, tmp_path):
    out = tmp_path / "adapt"
    proc = gaitlab("adapt", "--map", honest, "--scenario", "S1", "--trials", 2, "--out", out)
    assert proc.returncode == 0, proc.stderr
    config = json.loads((out / "config.json").read_text())["config"]
    assert config["backend"] == "mujoco"  # the trials run on the map's first engine, not on all of them


def _start(cmd, log):
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _scheduler_address(sched_file: Path, log: Path, timeout: float = 60.0) -> str:
    """The address in the scheduler file once the scheduler has written all of it (it may exist, empty or half
    written, before that)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            return json.loads(sched_file.read_text())["address"]
        except (OSError, ValueError, KeyError):
            time.sleep(0.2)
    raise AssertionError(f"no scheduler address in {sched_file} after {timeout:g} s:\n{log.read_text()}")


@pytest.mark.slow
def test_an_honest_build_on_a_real_dask_scheduler_is_bit_identical(honest, tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes (as on a cluster): the same map, byte for byte."""
    pytest.importorskip("distributed")
    dask = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask")
    if dask is None:
        pytest.skip("the dask command is not installed")
    sched_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    procs = [_start([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sched_file)], log)]
    try:
        address = _scheduler_address(sched_file, tmp_path / "dask.log")
        for _ in range(2):
            procs.append(_start([dask, "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                                 "--no-dashboard"], log))
        import distributed

        with distributed.Client(address, timeout=60) as client:  # a cluster whose workers are up
            client.wait_for_workers(2, timeout=120)
        out = tmp_path / "cluster"
        proc = gaitlab(*BUILD, "--address", address, "--out", out, timeout=240)
        assert proc.returncode == 0, proc.stderr
    finally:
        for p in procs:
            p.terminate()
        for p in procs:
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()
    local, cluster = load_map(honest), load_map(out)
    for a, b in ((local.solutions, cluster.solutions), (local.objectives, cluster.objectives),
                 (local.measures, cluster.measures), (local.index, cluster.index)):
        assert a.tobytes() == b.tobytes()
    assert local.digest() == cluster.digest()


# ------------------------------------------------------------------------------ bench groups
def test_leg_losses_fall_into_cullys_four_groups():
    from gaitlab.engine.robots import build_robot
    from gaitlab.engine.scenarios import expand
    from gaitlab.studies.adapt import loss_group

    robot = build_robot("hexapod")
    groups = [loss_group(s.name, robot) for s in expand("all-leg-loss")]
    assert [groups.count(g) for g in ("S1", "S2", "S3", "S4")] == [6, 3, 6, 6]
    # the named scenarios of the study are what their descriptions say
    assert [loss_group(n, robot) for n in ("S1", "S2", "S3", "S4")] == ["S1", "S2", "S3", "S4"]
    assert loss_group("leg-loss:FR+FL", robot) == "S4"  # the two front legs touch across the front
    assert loss_group("study-heavy", robot) is None and loss_group("intact", robot) is None


def test_group_summary_counts_runs_at_the_tripod_bar_and_at_the_cap():
    from gaitlab.engine.robots import build_robot
    from gaitlab.studies.adapt import group_markdown, group_summary

    def seed(share_tripod, played, stop, to_90):
        return {"share": share_tripod / 2, "share_tripod": share_tripod, "played": played, "evaluations": 20,
                "stop_reason": stop, "evals_to_90_tripod": to_90}

    rows = [{"optimizer": "ite", "scenario": "leg-loss:FR", "per_seed": [seed(1.2, 2, "ite_target", 1),
                                                                          seed(0.5, 20, "generations", None)]},
            {"optimizer": "ite", "scenario": "leg-loss:MR", "per_seed": [seed(0.95, 4, "ite_target", 3)]},
            {"optimizer": "ite", "scenario": "leg-loss:FR+MR", "per_seed": [seed(0.1, 20, "generations", None)]}]
    groups = group_summary(rows, build_robot("hexapod"), budget=20)
    assert [(g["group"], g["runs"], g["median_trials"], g["median_trials_to_90_tripod"], g["runs_at_90_tripod"],
             g["at_cap"]) for g in groups] == [("S1", 3, 4.0, 3.0, 2, 1), ("S4", 1, 20.0, None, 0, 1)]
    assert groups[0]["median_share_tripod"] == 0.95
    text = group_markdown(groups, 20)
    assert "| ite | S1 | 3 | 4 | 3 | 48 % | 95 % | 2/3 (67 %) | 1 |" in text
    assert "| ite | S4 | 1 | 20 | > 20 | 5 % | 10 % | 0/1 (0 %) | 1 |" in text
    assert "Mailer et al. 2021, 40k map | 2 / 3 / 7 / 18" in text


# ------------------------------------------------------------------------------ damage-aware priors
@pytest.fixture(scope="module")
def small_priors(tmp_path_factory):
    """The MuJoCo map's best 150 elites scored with the FR and ML legs shortened (MuJoCo at 1 ms)."""
    from gaitlab.studies.priors import build_priors, training_damages, write_priors_file

    bmap = load_map(MUJOCO_MAP)
    ps = build_priors(bmap, training_damages(["shortened:FR", "shortened:ML"]), top=150)
    assert ps.objectives.shape == (2, 150) and ps.map_digest == bmap.digest()
    return write_priors_file(ps, tmp_path_factory.mktemp("priors") / "priors.npz")


def test_an_interrupted_prior_build_goes_on_from_its_next_damage(tmp_path):
    """The scores of each finished damage are kept: a build stopped during its second damage and started
    again plays only the second damage, and gives the scores of an uninterrupted build (MuJoCo at 1 ms)."""
    from gaitlab.studies.priors import build_priors, training_damages

    bmap = load_map(MUJOCO_MAP)
    damages = training_damages(["shortened:FR", "shortened:ML"])
    partial = tmp_path / "p.partial.npz"

    def stop_in_second(rec):
        if rec["damage"] == damages[1][0]:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        build_priors(bmap, damages, top=6, progress=stop_in_second, partial=partial)
    assert partial.is_file()
    seen = []
    resumed = build_priors(bmap, damages, top=6, progress=seen.append, partial=partial)
    assert [(r["damage"], r["done"]) for r in seen] == [(damages[1][0], 12)]
    whole = build_priors(bmap, damages, top=6)
    assert np.array_equal(resumed.objectives, whole.objectives)
    # a partial file of another build (other elites) is not used
    other = []
    build_priors(bmap, damages, top=5, progress=other.append, partial=partial)
    assert [r["done"] for r in other] == [5, 10]


def test_a_prior_set_records_the_descriptors_of_its_episodes_and_a_replay_adds_them(tmp_path):
    """``gaitlab priors build`` keeps each elite's duty factors in the episode of its score under each damage;
    ``gaitlab priors descriptors`` plays a set without them again (MuJoCo at 1 ms) and adds the same ones. A set
    whose scores do not replay (here one altered by hand) is refused: its descriptors would be of other
    episodes."""
    import dataclasses

    from gaitlab.optimizers.priors import load_priors
    from gaitlab.studies.priors import build_priors, training_damages, write_priors_file

    bmap = load_map(MUJOCO_MAP)
    ps = build_priors(bmap, training_damages(["shortened:FR", "shortened:ML"]), top=4)
    d = ps.damaged_measures
    assert d.shape == (2, 4, 6) and ((0 <= d) & (d <= 1)).all() and not np.array_equal(d[0], d[1])
    bare = write_priors_file(dataclasses.replace(ps, damaged_measures=np.zeros((0, 0, 0))), tmp_path / "bare.npz")
    assert load_priors(bare).damaged_measures.size == 0
    proc = gaitlab("priors", "descriptors", bare, "--map", MUJOCO_MAP, "--out", tmp_path / "desc.npz")
    assert proc.returncode == 0, proc.stderr
    assert np.array_equal(load_priors(tmp_path / "desc.npz").damaged_measures, d)
    assert not list(tmp_path.glob("desc.npz.partial*"))
    objectives = ps.objectives.copy()
    objectives[1, 2] += 0.01
    forged = write_priors_file(dataclasses.replace(ps, objectives=objectives), tmp_path / "forged.npz")
    proc = gaitlab("priors", "descriptors", forged, "--map", MUJOCO_MAP, "--out", tmp_path / "x.npz")
    assert proc.returncode != 0 and "differ by up to 0.01 m from its record" in proc.stderr


def test_a_prior_build_whose_episodes_diverge_is_refused(tmp_path, absurd_gains):
    """Servo gains that blow up MuJoCo (test-only defect ``absurd-gains``, beyond what its sub-steps can
    integrate): such scores are the engine's failures, not the gaits', and the build says so in one line
    instead of writing them as flips."""
    from gaitlab.studies.priors import build_priors

    partial = tmp_path / "p.partial.npz"
    damages = [("shortened:FR", ({"name": "shorten-leg", "leg": "FR", "fraction": 0.3, "segments": "tibia+femur"},)),
               ("absurd", ({"name": "absurd-gains"},))]
    with pytest.raises(ConfigError) as err:
        build_priors(load_map(MUJOCO_MAP), damages, top=4, fidelity="draft", partial=partial)
    message = str(err.value)
    assert "the simulation diverged in 4 of 4 episodes under absurd on mujoco at the 'draft'" in message
    assert "--fidelity fine" in message and "\n" not in message
    # the shortened leg, integrated in sub-steps at 5 ms, passed: its scores are the partial file's
    assert np.load(partial)["objectives"].shape == (1, 4)


@pytest.fixture(scope="module")
def unscored_priors(tmp_path_factory):
    """A prior set of the MuJoCo map trained on the FR and ML legs shortened, its scores left at zero: what
    the refusals below read is which map and which damages it was made for, never the scores."""
    from gaitlab.optimizers.priors import PriorSet
    from gaitlab.studies.priors import training_damages, write_priors_file

    bmap = load_map(MUJOCO_MAP)
    damages = training_damages(["shortened:FR", "shortened:ML"])
    ps = PriorSet(rows=np.arange(10, dtype=np.int64), objectives=np.zeros((2, 10)),
                  labels=tuple(label for label, _ in damages), damages=tuple(specs for _, specs in damages),
                  map_digest=bmap.digest())
    return write_priors_file(ps, tmp_path_factory.mktemp("priors") / "unscored.npz")


def _recover(tmp_path, scenario, trials, **ite):
    from gaitlab.runs.lifecycle import start_run
    from gaitlab.runs.store import RunStore
    from gaitlab.studies.adapt import map_run_config

    bmap = load_map(MUJOCO_MAP)
    cfg = map_run_config(bmap, scenario, trials, seed=0, optimizer_config=ite)
    result = start_run(cfg, out=tmp_path / f"{scenario}-{'priors' if ite else 'plain'}".replace(":", "_"))
    return result.best_score, RunStore(result.path).read_metrics()


@pytest.mark.slow  # two IT&E runs of 8 trials each
def test_damage_aware_priors_beat_plain_ite_on_a_damage_they_were_not_trained_on(small_priors, tmp_path):
    plain, _ = _recover(tmp_path, "leg-loss:FR", 6)
    aware, metrics = _recover(tmp_path, "leg-loss:FR", 6, priors=str(small_priors))
    assert aware > plain + 0.2, (aware, plain)
    assert metrics[0]["prior"] == "intact"  # the first trial is plain IT&E's
    assert {m["prior"] for m in metrics} - {"intact"}  # then a damage repertoire explains the trials better


def test_a_run_on_a_training_damage_is_refused_in_one_line(unscored_priors, tmp_path):
    proc = gaitlab("adapt", "--scenario", "shortened:FR", "--trials", 2, "--map", MUJOCO_MAP,
                   "--ite-opt", f"priors={unscored_priors}",
                   "--defect", "noise:std=0.02", "--out", tmp_path / "r")
    assert proc.returncode == 2, proc.stderr
    assert "no test damage may inform its own prior" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()


def test_priors_made_for_another_map_are_refused(unscored_priors, tmp_path):
    proc = gaitlab("adapt", "--scenario", "S1", "--trials", 1, "--map", "hexapod-sincos-safe", "--ite-opt",
                   f"priors={unscored_priors}", "--out", tmp_path / "r")
    assert proc.returncode == 2 and "made for another map" in proc.stderr, proc.stderr


def test_the_chosen_repertoire_can_set_the_stop_bar(unscored_priors):
    """With ``stop_prior=chosen`` the bar is the GP of the repertoire in use: after a 0.7 m trial (0.14 m/s)
    that the mean repertoire (a third of the intact map's speeds: 0.144 m/s at its best) explains better than
    the intact map, that repertoire's best prediction is near the trial itself and the search stops; plain
    IT&E's bar (90 % of the intact map's best, 2.165 m) does not."""
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.robots import build_robot
    from gaitlab.optimizers.ite import IntelligentTrialAndError

    bmap = load_map(MUJOCO_MAP)
    space = SinCosController(build_robot(bmap.robot), bmap.controller_config).space
    stops = {}
    for bar in ("intact", "chosen"):
        ite = IntelligentTrialAndError(space, {"map": MUJOCO_MAP, "priors": str(unscored_priors), "stop_prior": bar},
                                       rng=np.random.default_rng(0))
        params = ite.ask()
        ite.tell(params, np.array([0.7]))
        assert ite.prior_labels[ite.prior_choice] == "mean"
        stops[bar] = ite.stop()
    assert stops == {"intact": {}, "chosen": {"ite_target": True}}
    with pytest.raises(ValueError, match="stop_prior"):
        IntelligentTrialAndError(space, {"map": MUJOCO_MAP, "priors": str(unscored_priors), "stop_prior": "never"})


def test_without_retry_every_trial_plays_a_gait_not_played_yet(unscored_priors):
    """A trial that walks farther than the map predicts anywhere makes its gait the GP's best: M-BOA plays it
    again (``retry``, the default), ``retry=false`` plays the best of the others, and five trials play five
    gaits whatever they walk."""
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.robots import build_robot
    from gaitlab.optimizers.ite import IntelligentTrialAndError

    bmap = load_map(MUJOCO_MAP)
    space = SinCosController(build_robot(bmap.robot), bmap.controller_config).space
    played = {}
    for retry in (True, False):
        ite = IntelligentTrialAndError(space, {"map": MUJOCO_MAP, "priors": str(unscored_priors), "retry": retry})
        rows = []
        for score in (10.0, 0.5, 3.0, -10.0, 2.0):
            params = ite.ask()
            rows.append(ite.generation_metrics()["cell"])
            assert np.array_equal(params[0], bmap.solutions[np.flatnonzero(bmap.index == rows[-1])[0]])
            ite.tell(params, np.array([score]))
        played[retry] = rows
    assert played[True][1] == played[True][0] and len(set(played[True])) < 5
    assert len(set(played[False])) == 5 and played[False][0] == played[True][0]


def _unscored(damage_names, tmp_path, name):
    """A prior set of the MuJoCo map's best 10 elites over ``damage_names`` whose scores differ per damage
    and elite ((k + 1) j / 3 m for elite j under the k-th): what leave-one-out reads is which damages it holds."""
    from gaitlab.optimizers.priors import PriorSet
    from gaitlab.studies.priors import training_damages, write_priors_file

    damages = training_damages(damage_names)
    bmap = load_map(MUJOCO_MAP)
    ps = PriorSet(rows=np.argsort(-bmap.objectives, kind="stable")[:10].astype(np.int64),
                  objectives=np.arange(1.0, len(damages) + 1)[:, None] * np.arange(10.0)[None] / 3,
                  labels=tuple(label for label, _ in damages), damages=tuple(specs for _, specs in damages),
                  map_digest=bmap.digest())
    return write_priors_file(ps, tmp_path / f"{name}.npz")


def test_leave_one_out_priors_drop_every_damage_that_shares_a_lost_leg_with_the_run(tmp_path):
    """``leave_out=true``: a run on FR+MR drops the repertoires of FR, of FR+MR and of MR+RR (each loses a leg
    the run has lost) and keeps ML's; the repertoires left are exactly those of a prior set trained on ML
    alone (with ML's scores in the same place), so no repertoire of a tested leg informs the trials."""
    from gaitlab.controllers.sincos import SinCosController
    from gaitlab.engine.robots import build_robot
    from gaitlab.engine.scenarios import get_scenario
    from gaitlab.optimizers.ite import IntelligentTrialAndError

    bmap = load_map(MUJOCO_MAP)
    space = SinCosController(build_robot(bmap.robot), bmap.controller_config).space
    full = _unscored(["leg-loss:FR", "leg-loss:ML", "leg-loss:FR+MR", "leg-loss:MR+RR"], tmp_path, "full")
    assert IntelligentTrialAndError.training_damages({"priors": str(full), "leave_out": True}) == ()
    assert len(IntelligentTrialAndError.training_damages({"priors": str(full)})) == 4
    ite = IntelligentTrialAndError(space, {"map": MUJOCO_MAP, "priors": str(full), "leave_out": True})
    assert ite.prior_labels == ("intact", "mean", "leg-loss:FR", "leg-loss:ML", "leg-loss:FR+MR", "leg-loss:MR+RR")
    ite.leave_out(tuple(dict(d) for d in get_scenario("leg-loss:FR+MR").defects) + ({"name": "noise", "std": 0.02},))
    assert ite.left_out == ("leg-loss:FR", "leg-loss:FR+MR", "leg-loss:MR+RR")
    assert ite.prior_labels == ("intact", "mean", "leg-loss:ML")
    # ML's scores (2 j / 3 m) sit where a prior set holding ML alone would put them
    from gaitlab.optimizers.priors import PriorSet
    from gaitlab.studies.priors import training_damages, write_priors_file

    (label, specs), = training_damages(["leg-loss:ML"])
    alone = write_priors_file(PriorSet(rows=np.argsort(-bmap.objectives, kind="stable")[:10].astype(np.int64),
                                       objectives=2 * np.arange(10.0)[None] / 3,
                                       labels=(label,), damages=(specs,), map_digest=bmap.digest()),
                              tmp_path / "alone.npz")
    other = IntelligentTrialAndError(space, {"map": MUJOCO_MAP, "priors": str(alone)})
    assert other.prior_labels == ite.prior_labels and np.array_equal(other._priors, ite._priors)
    # first_prior=mean: the first trial is the mean repertoire's best elite, not the intact map's
    first = IntelligentTrialAndError(space, {"map": MUJOCO_MAP, "priors": str(alone), "first_prior": "mean"})
    assert other.prior_labels[other.prior_choice] == "intact" and first.prior_labels[first.prior_choice] == "mean"
    mean = other._priors[1]
    chosen = first.ask()[0]
    assert np.array_equal(chosen, bmap.solutions[int(np.argmax(mean))])
    assert not np.array_equal(chosen, bmap.solutions[int(np.argmax(other._priors[0]))])
    # a checkpoint remembers what was left out
    with pytest.raises(ValueError, match="left out"):
        other.load_state_dict(ite.state_dict())
    # without leave_out the same run is refused: its damage is a training damage
    with pytest.raises(ConfigError, match="no test damage may inform its own prior"):
        from gaitlab.engine.damage import check_not_trained_on

        check_not_trained_on(get_scenario("leg-loss:FR+MR").defects,
                             IntelligentTrialAndError.training_damages({"priors": str(full)}), "ite")


@pytest.mark.parametrize("name, family", [("hexapod-sincos-grown-training", "prior-training"),
                                          ("hexapod-sincos-grown-mirrored", "prior-training-mirrored"),
                                          ("hexapod-sincos-grown-mixed", "prior-training-mixed")])
def test_the_shipped_training_priors_are_the_default_maps_elites_under_their_training_damages_at_1_ms(name, family):
    """The damage-aware prior sets of the default map: its 1,000 best elites under the 12 ``prior-training``
    damages (legs shortened), the 16 ``prior-training-mirrored`` ones (and their pairs' mirror images) and the
    30 ``prior-training-mixed`` ones (with weak motors and seized femurs), played on MuJoCo at 1 ms, none of
    them a flip for most; the other sets' first 12 damages are the first set's, score for score."""
    from gaitlab.engine.scenarios import expand
    from gaitlab.optimizers.maps import DEFAULT_MAP
    from gaitlab.optimizers.priors import load_priors

    ps, bmap = load_priors(name), load_map(None)
    assert bmap.source.endswith(DEFAULT_MAP) and ps.map_digest == bmap.digest() and ps.backend == "mujoco@fine"
    assert list(ps.labels) == [s.name for s in expand(family)]
    if family != "prior-training":
        assert np.array_equal(ps.objectives[:12], load_priors("hexapod-sincos-grown-training").objectives)
    assert np.array_equal(ps.rows, np.argsort(-bmap.objectives, kind="stable")[:1000])
    assert np.isfinite(ps.objectives).all() and ps.versions.get("mujoco")
    # a diverged episode scores as a flip (-10): under every damage most elites walk instead
    assert (np.mean(ps.objectives <= -10, axis=1) < 0.5).all()


@pytest.mark.parametrize("map_name", ["hexapod-sincos-symmetric", "hexapod-sincos-grown"])
def test_the_shipped_leave_one_out_priors_are_their_maps_elites_under_the_21_losses(map_name):
    from gaitlab.engine.scenarios import expand
    from gaitlab.optimizers.priors import load_priors

    ps, bmap = load_priors(f"{map_name}-losses"), load_map(map_name)
    assert ps.map_digest == bmap.digest() and ps.backend == "mujoco@draft"
    assert list(ps.labels) == [s.name for s in expand("all-leg-loss")]
    assert ps.damages == tuple(tuple(dict(d) for d in s.defects) for s in expand("all-leg-loss"))
    assert np.array_equal(ps.rows, np.argsort(-bmap.objectives, kind="stable")[:1000])
    assert ps.versions.get("mujoco") and np.isfinite(ps.objectives).all()


def test_a_leave_one_out_run_plays_its_trials_without_the_damages_of_its_legs(tmp_path):
    """Through the CLI on MuJoCo: with ``leave_out=true`` a run on a training damage runs (two trials) instead
    of being refused."""
    full = _unscored(["leg-loss:FR", "leg-loss:ML"], tmp_path, "full")
    proc = gaitlab("adapt", "--scenario", "leg-loss:FR", "--trials", 2, "--map", MUJOCO_MAP,
                   "--ite-opt", f"priors={full}", "--out", tmp_path / "refused")
    assert proc.returncode == 2 and "no test damage may inform its own prior" in proc.stderr, proc.stderr
    proc = gaitlab("adapt", "--scenario", "leg-loss:FR", "--trials", 2, "--map", MUJOCO_MAP,
                   "--ite-opt", f"priors={full},leave_out=true", "--out", tmp_path / "r")
    assert proc.returncode == 0, proc.stderr
    assert "priors: left out 1 training damage(s) sharing a defect with the run's: leg-loss:FR" in proc.stdout
    metrics = [json.loads(line) for line in (tmp_path / "r" / "metrics.jsonl").read_text().splitlines()]
    assert metrics[0]["left_out"] == ["leg-loss:FR"] and all("left_out" not in m for m in metrics[1:])
    assert len(metrics) >= 1 and {m["prior"] for m in metrics} <= {"intact", "mean", "leg-loss:ML"}


def _benchmark(name: str):
    """The script benchmarks/NAME.py, imported as a module."""
    import importlib.util

    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow  # four engine variants, 5 s episodes
def test_the_symmetric_map_is_the_honest_map_with_honestly_scored_mirror_images():
    """hexapod-sincos-symmetric: each cell holds the honest map's elite or a better one; the others are mirror
    images of honest elites, and replayed on the map's four engine entries they score their recorded worst."""
    from gaitlab.runs.build import build_components
    from gaitlab.studies.adapt import score_params

    sym, honest = load_map("hexapod-sincos-symmetric"), load_map("hexapod-sincos-honest")
    assert sym.backend == honest.backend and sym.aggregate == "min" and sym.engines == honest.engines
    where = {int(c): k for k, c in enumerate(sym.index)}
    assert len(where) == sym.size  # one elite a cell
    assert all(sym.objectives[where[int(c)]] >= o for c, o in zip(honest.index, honest.objectives))
    own = {s.tobytes() for s in honest.solutions}
    new = [k for k, s in enumerate(sym.solutions) if s.tobytes() not in own]
    assert len(new) > 1000
    cfg = RunConfig(backend=sym.backend, aggregate="min", controller=sym.controller,
                    controller_config=dict(sym.controller_config), robot=sym.robot, duration=sym.duration,
                    control_dt=sym.control_dt, early_stop=True)
    comps = build_components(RunConfig(controller=sym.controller, controller_config=dict(sym.controller_config),
                                       duration=0.1), get_registry())
    try:
        from gaitlab.api.robot import mirror_columns

        cols = mirror_columns(comps.controller.space.names, comps.controller.robot)
    finally:
        comps.close()
    best_new = sorted(new, key=lambda k: -sym.objectives[k])[:2]
    for k in best_new:  # the mirror image of an honest elite
        assert sym.solutions[k][cols].tobytes() in own
    scores = score_params(cfg, sym.solutions[best_new])
    assert np.allclose(scores, sym.objectives[best_new], atol=1e-9), (scores, sym.objectives[best_new])


@pytest.mark.slow  # four engine variants, 5 s episodes
def test_the_default_map_is_scored_at_its_worst_on_its_four_engine_entries():
    """hexapod-sincos-grown (the default): the honest recipe, longer, then closed under mirror images; its two
    best elites replayed on MuJoCo at 1, 2 and 5 ms and on PyBullet score exactly their recorded worst."""
    from gaitlab.studies.adapt import score_params

    grown, honest = load_map(), load_map("hexapod-sincos-honest")
    assert Path(grown.source).stem == "hexapod-sincos-grown"
    assert grown.backend == honest.backend and grown.aggregate == "min" and grown.engines == honest.engines
    assert len({int(c) for c in grown.index}) == grown.size and grown.size > load_map("hexapod-sincos-symmetric").size
    cfg = RunConfig(backend=grown.backend, aggregate="min", controller=grown.controller,
                    controller_config=dict(grown.controller_config), robot=grown.robot, duration=grown.duration,
                    control_dt=grown.control_dt, early_stop=True)
    best = np.argsort(-grown.objectives, kind="stable")[:2]
    scores = score_params(cfg, grown.solutions[best])
    assert np.allclose(scores, grown.objectives[best], atol=1e-9), (scores, grown.objectives[best])



def test_the_stop_rule_picked_on_training_runs_is_the_quickest_within_the_margins():
    """``ite_stop.py --pick``, worked by hand on 50 runs of a 10-trial cap (tripod 1 m): each run's best is
    0.5 m after trial 1, 1.5 m after trial 2 and 2.0 m after trial 3. ``intact@0.9`` stops at trial 3 (2.0 m),
    ``intact@0.5`` at trial 1 (0.5 m: every run below 90 % of the tripod, out), ``intact@0.7`` at trial 2
    (1.5 m: 75 % of the base share, out); ``intact@0.8`` and ``chosen@0.9`` stop one run at trial 2 and the
    others at 3 (the median share holds: eligible, no quicker). With a 30 % share margin ``intact@0.7`` is
    picked."""
    mod = _benchmark("ite_stop")
    best = [0.5, 1.5, 2.0] + [2.0] * 7
    stops = {"intact@0.9": 3, "intact@0.8": 3, "intact@0.7": 2, "intact@0.5": 1, "chosen@0.9": 3}
    runs = [{"stops": dict(stops), "best": best, "played": 10, "budget": 10, "tripod": 1.0} for _ in range(50)]
    runs[0]["stops"]["intact@0.8"] = runs[0]["stops"]["chosen@0.9"] = 2
    rules = ["intact@0.9", "intact@0.8", "intact@0.7", "intact@0.5", "chosen@0.9"]
    rule, lines = mod.pick(runs, rules)
    assert rule == "intact@0.9" and len(lines) == 5
    assert "intact@0.5: 1 trials, 0/50 runs" in lines[3] and lines[3].endswith("out")
    assert lines[2].endswith("out") and lines[1].endswith("eligible")
    mod.PICK_SHARE = 0.3
    assert mod.pick(runs, rules)[0] == "intact@0.7"


def test_the_noisy_bound_plays_each_seed_as_a_benchmark_run_of_that_seed_meets_it(tmp_path):
    """``map_upper_bound.py --noise``: the elites played under seed s's servo noise score what a benchmark run
    of seed s measures when its IT&E plays them (the same realisation in every trial), and the bound per
    seed is the best of them as a share of the own reference (MuJoCo, 1 s episodes, a 4-elite map)."""
    from gaitlab.optimizers.maps import prune_map_file
    from gaitlab.studies.adapt import run_bench

    mod = _benchmark("map_upper_bound")
    full = load_map(None)
    small = tmp_path / "top4.npz"
    prune_map_file(full.source, str(small), float(np.sort(full.objectives)[-4]))
    bmap = load_map(str(small))
    scores = mod.play_elites("S1", bmap, 1.0)
    own = mod.bench_references("S1", bmap, 1.0)["intact_map_best"]
    part, rows, noisy = mod.noisy_bound("S1", bmap, 1.0, scores, 0.02, 2, bmap.size, own)
    assert noisy.shape == (2, bmap.size) and sorted(rows) == list(range(bmap.size))
    assert part["best_m"] == [round(float(v), 4) for v in noisy.max(axis=1)]
    assert part["best_share_of_own"][1] == round(float(noisy[1].max() / own), 3)
    assert not np.allclose(noisy[1], scores[rows])  # the noise moves the scores
    summary = run_bench(["S1"], ["ite"], [1], 2, tmp_path / "bench", bmap, duration=1.0, noise=0.02)
    (run,) = (tmp_path / "bench" / "runs").glob("*/*")
    played = []
    for m in (json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()):
        k = list(rows).index(int(np.flatnonzero(bmap.index == m["cell"])[0]))
        assert m["measured"] == pytest.approx(noisy[1, k], abs=1e-9)
        played.append(m["measured"])
    vs = mod.against(summary, "S1", noisy.max(axis=1), own, 0.02)  # the run of seed 1 against seed 1's bound
    assert vs["runs"] == 1 and vs["shares_of_bound"] == [round(max(played) / noisy[1].max(), 3)]
    assert vs["runs_above_bound"] == 0  # every elite of the map is in the bound: no run can end above it
    with pytest.raises(SystemExit, match="noise"):
        mod.against(summary, "S1", noisy.max(axis=1), own, 0.05)
