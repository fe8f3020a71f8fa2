"""Intelligent Trial and Error (Cully, Clune, Tarapore & Mouret 2015): recover from damage in a few trials.

IT&E's adaptation step (M-BOA) searches a behaviour-performance map built on the intact robot
(:mod:`gaitlab.optimizers.map_elites`) for a gait that still works on the damaged one. A Gaussian process
over the map's descriptors, whose prior mean is the map's performance, predicts every cell's performance
on the damaged robot; each trial plays the gait of the cell with the highest upper confidence bound
``mu + kappa * sigma`` for one episode and updates the GP with the measured score. The search stops when
the best trial reaches ``alpha`` (90 %) of the best predicted performance, or when the run's trial budget
(its generations) is spent.

One generation = one trial = one episode (B = 1). The GP works in speed [m/s], as in the paper, whose
hyperparameters are the defaults (Matern 5/2, noise variance 0.001, kappa 0.05, alpha 0.9) but for the
length scale: 0.2 descriptor units, not the paper's 0.4 (docs/benchmarks.md, "IT&E's length scale": over the
21 leg losses it ends 94 % of the default map's runs at 90 % of the intact tripod, 0.3 80 %). The map's distances are divided by its episode length, a trial's score by the trial's, so trials may be longer than
the map's episodes (the study's 10 s against a 5 s map).
Predictions are reported in the trial's score units (speed x trial length).

With ``priors=FILE`` (a prior set: :mod:`gaitlab.optimizers.priors`), the GP's prior mean is not the intact
map alone: the candidates are the prior set's elites, scored under training damages, and after each trial IT&E
uses the prior repertoire (the intact map, the mean over intact and damages, or one damage) under which the
trials so far are likeliest (Pautrat et al. 2018), starting from the intact map (the first trial is plain
IT&E's) or, with ``first_prior=mean``, from the mean repertoire; it stops as plain IT&E does, by the intact
map's GP, or with ``stop_prior=chosen`` by the GP of the repertoire in use. A run on a damage the priors were
trained on is refused; with ``leave_out=true`` the priors may hold the damages a benchmark tests (a prior set
over the 21 leg losses), and a run drops every training damage that shares a defect with its own (a lost leg
it has lost too) before its first trial: leave-one-out, with no repertoire of the tested legs. A prior set
with specialists (``gaitlab priors evolve``: gaits evolved on the training damages themselves) adds them to
the candidates, each at its intact descriptor, with its scores under the training damages as its priors.
With ``descriptor_sd`` the repertoires are judged on the trials' behaviour descriptors too (each foot's duty
factor as the trial measured it, against the one each repertoire recorded for that gait under its damage).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.api.errors import ConfigError
from gaitlab.api.optimizer import Optimizer
from gaitlab.optimizers.gp import MapPriorGP
from gaitlab.optimizers.maps import load_map


@dataclass(frozen=True)
class IteConfig:
    """Options of ``ite``.

    Attributes:
        map: path of the map (``.npz`` or a map-elites run folder) or the name of a shipped map; empty: the
            default map shipped with gaitlab.
        alpha: stop once the best trial reaches this share of the best predicted performance.
        kappa: UCB exploration weight.
        length_scale: Matern 5/2 length scale, in descriptor units (Cully et al. 2015: 0.4).
        variance: kernel signal variance [(m/s)^2]; noise: observation noise variance [(m/s)^2].
        floor: trial scores [m] below it enter the GP as ``floor`` (a flipped robot scores -10 by the
            fitness's convention, but it walked nowhere: as a performance it is 0 m, and a -10 outlier
            would drag down the prediction of every cell around it).
        priors: path of a prior set made for this map (``gaitlab priors build``); empty: the map's own
            intact scores are the one prior.
        stop_prior: with ``priors``, which repertoire's GP sets the stop's bar (``alpha`` of its best
            prediction): ``intact`` (plain IT&E's bar: the priors steer which gaits are tried, not when the
            search ends) or ``chosen`` (the repertoire in use after each trial, as Pautrat et al. 2018 stop:
            a damage repertoire predicts less, so the search ends sooner).
        leave_out: with ``priors``, instead of refusing a run on a training damage, drop every training damage
            that shares a defect with the run's (every repertoire in which one of the run's lost legs is lost):
            leave-one-out priors, which no tested damage informs.
        first_prior: with ``priors``, the repertoire of the first trial, before any trial can be explained:
            ``intact`` (plain IT&E's first trial, the map's best gait) or ``mean`` (the mean over intact and the
            training damages: a gait that walks under many damages; Pautrat et al. 2018 start from it).
        retry: a candidate already tried may be tried again (M-BOA's acquisition over every cell, as in Cully et
            al. 2015); ``false``: each trial plays the best candidate not tried yet. With ``priors`` the repertoire
            that picks the trials need not be the one whose GP sets the stop (``stop_prior=intact``), and a run can
            spend the rest of its budget replaying the gait that repertoire rates best, below the stop's bar.
        mixture: with ``priors``, after the first trial each candidate's prediction is every repertoire's GP
            weighted by the repertoire's posterior probability given the trials (equal prior probabilities: the
            softmax of the marginal likelihoods; Bayesian model averaging) instead of the likeliest repertoire's
            alone; the UCB uses the mixture's mean and standard deviation. The stop is unchanged.
        descriptor_sd: with ``priors`` that hold the candidates' behaviour descriptors under each training damage
            (``gaitlab priors descriptors``), the repertoires are judged on how the trials walked as well as how
            far: each trial's descriptor (the map's measure, e.g. each foot's duty factor: a lost leg never
            touches) enters each repertoire's likelihood as an isotropic Gaussian of this standard deviation
            [descriptor units] around the descriptor that repertoire gives the gait played; 0: the scores alone.
    """

    map: str = ""
    alpha: float = 0.9
    kappa: float = 0.05
    length_scale: float = 0.2
    variance: float = 1.0
    noise: float = 1e-3
    floor: float = 0.0
    priors: str = ""
    stop_prior: str = "intact"
    leave_out: bool = False
    first_prior: str = "intact"
    retry: bool = True
    mixture: bool = False
    descriptor_sd: float = 0.0

    def __post_init__(self):
        if not 0 < self.alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")
        if self.kappa < 0 or not self.length_scale > 0 or not self.variance > 0 or not self.noise > 0:
            raise ValueError("kappa must be >= 0, length_scale, variance and noise > 0")
        if not self.descriptor_sd >= 0:
            raise ValueError(f"descriptor_sd must be >= 0, got {self.descriptor_sd}")
        if self.stop_prior not in ("intact", "chosen"):
            raise ValueError(f"stop_prior must be 'intact' or 'chosen', got {self.stop_prior!r}")
        if self.first_prior not in ("intact", "mean"):
            raise ValueError(f"first_prior must be 'intact' or 'mean', got {self.first_prior!r}")


class IntelligentTrialAndError(Optimizer):
    """Map-based Bayesian optimisation (Matern 5/2 GP with the map as prior mean, UCB), one trial a generation."""

    name = "ite"
    Config = IteConfig
    searches_map = True

    @classmethod
    def training_damages(cls, config) -> tuple[tuple[dict, ...], ...]:
        """The damages of the prior set given as ``priors`` (none without one)."""
        from gaitlab.api.config import build_config
        from gaitlab.optimizers.priors import load_priors

        conf = build_config(cls.Config, config, f"optimizer {cls.name!r}")
        if not conf.priors or conf.leave_out:  # leave_out: the run drops the damages it shares (leave_out())
            return ()
        return load_priors(conf.priors).damages

    @classmethod
    def required_measures(cls, config: Any = None) -> tuple[str, ...]:
        """The map's measure with ``descriptor_sd`` (the trials' descriptors judge the repertoires); else none."""
        from gaitlab.api.config import build_config

        conf = build_config(cls.Config, config, f"optimizer {cls.name!r}")
        return (load_map(conf.map or None).measure,) if conf.descriptor_sd > 0 else ()

    def __init__(self, space, config: Any = None, rng: np.random.Generator | None = None,
                 initial: np.ndarray | None = None):
        super().__init__(space, config, rng=rng, initial=initial)
        self.map = load_map(self.config.map or None)
        if self.map.size == 0:
            raise ConfigError(f"optimizer 'ite': the map {self.map.source!r} is empty")
        if self.map.solutions.shape[1] != space.size:
            raise ConfigError(f"optimizer 'ite': the map {self.map.source!r} holds gaits of {self.map.solutions.shape[1]} "
                              f"parameters ({self.map.controller} {self.map.controller_config}), the run's controller "
                              f"has {space.size}: run with the map's controller and options")
        self.trial_duration = self.map.duration  # [s], set by episode_duration before each trial is scored
        self._prior_set = self._load_prior_set()
        #: the candidates' gaits (N + E, P) and intact descriptors (N + E, D): the map's N elites, then the prior
        #: set's E specialists (candidate ids N.. N + E - 1)
        self._solutions, self._measures = self._candidates()
        self._cells: dict[int, int] = {}
        #: labels of the training damages left out for this run's damage (:meth:`leave_out`)
        self.left_out: tuple[str, ...] = ()
        self._rows, self._priors, self.prior_labels = self._prior_repertoires()
        self._descriptors = self._prior_descriptors()
        self._position = {int(r): k for k, r in enumerate(self._rows)}
        self.prior_choice = self._first()  # the repertoire in use (index into prior_labels)
        self.tested: list[int] = []
        self.measured: list[float] = []
        self.observed: list[list[float]] = []  # (T, D) the trials' descriptors (descriptor_sd > 0)
        self.durations: list[float] = []
        self._last: dict = {}
        self._ll_key: tuple | None = None  # (trials, repertoires) of the cached log-likelihoods

    # ------------------------------------------------------------------------------ the priors
    def _load_prior_set(self):
        """The prior set of ``priors`` checked against the map, or None without one."""
        if not self.config.priors:
            return None
        from gaitlab.optimizers.priors import load_priors

        ps = load_priors(self.config.priors)
        if ps.map_digest != self.map.digest():
            raise ConfigError(f"optimizer 'ite': the prior set {ps.source!r} was made for another map than "
                              f"{self.map.source!r} (rebuild it with 'gaitlab priors build')")
        if ps.rows.size == 0 or ps.rows.min() < 0 or ps.rows.max() >= self.map.size:
            raise ConfigError(f"optimizer 'ite': the prior set {ps.source!r} names rows outside the map")
        if self.config.descriptor_sd > 0 and ps.damaged_measures.size == 0:
            raise ConfigError(f"optimizer 'ite': descriptor_sd needs a prior set with the candidates' descriptors under "
                              f"its damages; {ps.source!r} has none (add them with 'gaitlab priors descriptors')")
        if ps.n_gaits and (ps.gaits.shape[1] != self.map.solutions.shape[1]
                           or ps.gait_measures.shape[1] != self.map.measures.shape[1]):
            raise ConfigError(f"optimizer 'ite': the specialists of {ps.source!r} have {ps.gaits.shape[1]} parameters and "
                              f"{ps.gait_measures.shape[1]} descriptor values, the map's elites "
                              f"{self.map.solutions.shape[1]} and {self.map.measures.shape[1]}")
        return ps

    def _candidates(self) -> tuple[np.ndarray, np.ndarray]:
        """(N + E, P) gaits and (N + E, D) intact descriptors of every candidate: the map's elites, then the
        prior set's specialists."""
        ps = self._prior_set
        if ps is None or not ps.n_gaits:
            return self.map.solutions, self.map.measures
        return np.vstack([self.map.solutions, ps.gaits]), np.vstack([self.map.measures, ps.gait_measures])

    def _cell(self, i: int) -> int:
        """The grid cell of candidate ``i``: an elite's own, a specialist's from its intact descriptor."""
        if i < self.map.size:
            return int(self.map.index[i])
        if i not in self._cells:
            from ribs.archives import GridArchive

            grid = GridArchive(solution_dim=1, dims=list(self.map.bins), ranges=[tuple(r) for r in self.map.ranges])
            clipped = np.clip(self._measures[i], self.map.ranges[:, 0], self.map.ranges[:, 1])
            self._cells[i] = int(grid.index_of(clipped[None])[0])
        return self._cells[i]

    def leave_out(self, damage: tuple[dict, ...]) -> None:
        """With ``leave_out``, drop the training damages that share a defect with the run's ``damage`` (their
        labels go to :attr:`left_out`); the repertoires are rebuilt from the others."""
        if self._prior_set is None or not self.config.leave_out:
            return
        from gaitlab.engine.damage import canonical_spec

        have = {canonical_spec(dict(d)) for d in damage}
        keep = [k for k, dmg in enumerate(self._prior_set.damages)
                if not {canonical_spec(dict(s)) for s in dmg} & have]
        self.left_out = tuple(lab for k, lab in enumerate(self._prior_set.labels) if k not in keep)
        self._rows, self._priors, self.prior_labels = self._prior_repertoires(keep)
        self._descriptors = self._prior_descriptors(keep)
        self._position = {int(r): k for k, r in enumerate(self._rows)}
        self.prior_choice = self._first()

    def _prior_repertoires(self, keep: list[int] | None = None) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
        """(C,) candidate ids (every elite, then the specialists of the damages kept), (R, C) the R prior
        repertoires' speeds there [m/s] and R labels: the intact map alone without ``priors``; with them, the
        intact map, the mean over intact and the K training damages kept (``keep``: their indices in the prior
        set; all by default), and each of them. An elite the prior set did not score keeps, under a damage, its
        intact speed times the median share the scored elites keep under it; a specialist's intact speed is
        its intact score's, floored as the damaged scores are."""
        speed = self.map.objectives / self.map.duration
        n = self.map.size
        ps = self._prior_set
        keep = list(range(len(ps.labels))) if ps is not None and keep is None else keep
        if ps is None or not keep:
            return np.arange(n), speed[None], ("intact",)
        m = len(ps.rows)
        scored = np.maximum(ps.objectives[keep], self.config.floor) / self.map.duration  # (K, M + E), flips at the floor
        base = np.maximum(speed[ps.rows], 1e-9)
        shares = np.median(scored[:, :m] / base, axis=1)  # (K,)
        damaged = speed[None] * shares[:, None]  # (K, N)
        damaged[:, ps.rows] = scored[:, :m]
        # the specialists of the damages kept whose searches ran on a damage kept too
        gaits = np.flatnonzero(np.isin(ps.gait_damages, keep) & np.isin(ps.gait_sources, keep))
        rows = np.concatenate([np.arange(n), n + gaits])
        intact = np.concatenate([speed, np.maximum(ps.gait_intact[gaits], self.config.floor) / self.map.duration])
        damaged = np.hstack([damaged, scored[:, m + gaits]])
        stack = np.vstack([intact[None], damaged])
        labels = tuple(ps.labels[k] for k in keep)
        return rows, np.vstack([intact[None], stack.mean(axis=0)[None], damaged]), ("intact", "mean", *labels)

    def _prior_descriptors(self, keep: list[int] | None = None) -> np.ndarray | None:
        """(R, C, D) the descriptor each repertoire gives each candidate (rows as :meth:`_prior_repertoires`):
        intact, the map's (a specialist's, its intact one); under a damage, the prior set's record (NaN for an
        elite it did not score); the mean repertoire, their mean. None without ``descriptor_sd``."""
        ps = self._prior_set
        if self.config.descriptor_sd <= 0 or ps is None or len(self._priors) == 1:
            return None
        keep = list(range(len(ps.labels))) if keep is None else keep
        m, n = len(ps.rows), self.map.size
        gaits = self._rows[n:] - n
        intact = self._measures[self._rows]  # (C, D)
        damaged = np.full((len(keep), len(self._rows), intact.shape[1]), np.nan)
        damaged[:, ps.rows] = ps.damaged_measures[keep][:, :m]
        damaged[:, n:] = ps.damaged_measures[keep][:, m + gaits]
        stack = np.concatenate([intact[None], damaged])
        with np.errstate(invalid="ignore"):
            mean = np.nanmean(stack, axis=0)[None]
        return np.concatenate([intact[None], mean, damaged])

    def _descriptor_log_likelihoods(self) -> np.ndarray:
        """(R,) each repertoire's log-likelihood of the trials' descriptors (isotropic Gaussian, ``descriptor_sd``,
        up to a constant all repertoires share); a trial whose gait some repertoire has no descriptor for, or whose
        descriptor was not measured, counts for none."""
        out = np.zeros(len(self._priors))
        if self._descriptors is None:
            return out
        sd = self.config.descriptor_sd
        for i, obs in zip(self.tested, self.observed):
            pred = self._descriptors[:, self._position[i]]  # (R, D)
            obs = np.asarray(obs, dtype=float)
            if obs.shape != pred.shape[1:] or not (np.isfinite(pred).all() and np.isfinite(obs).all()):
                continue
            out -= 0.5 * ((pred - obs) ** 2).sum(axis=1) / sd ** 2
        return out

    # ------------------------------------------------------------------------------ the GP
    def _gp(self, prior: int | None = None) -> MapPriorGP:
        c = self.config
        k = self.prior_choice if prior is None else prior
        gp = MapPriorGP(self._measures[self._rows], self._priors[k], c.length_scale, c.variance, c.noise)
        for i, v, d in zip(self.tested, self.measured, self.durations):
            gp.observe(self._position[i], max(v, self.config.floor) / d)
        return gp

    def _first(self) -> int:
        """The repertoire of the first trial (``first_prior``): index into :attr:`prior_labels`."""
        return 1 if self.config.first_prior == "mean" and len(self.prior_labels) > 1 else 0

    def _log_likelihoods(self) -> np.ndarray:
        """(R,) each repertoire's log-likelihood of the trials so far: its GP's log marginal likelihood of the scores,
        plus with ``descriptor_sd`` that of their descriptors (computed once per trial)."""
        key = (len(self.tested), len(self._priors))
        if self._ll_key != key:
            self._ll = np.array([self._gp(k).log_likelihood() for k in range(len(self._priors))])
            self._ll += self._descriptor_log_likelihoods()
            self._ll_key = key
        return self._ll

    def _choose_prior(self) -> int:
        """The repertoire whose GP gives the trials so far the highest marginal likelihood (the first on ties);
        before any trial, ``first_prior``'s."""
        if len(self._priors) == 1 or not self.tested:
            return self._first()
        return int(np.argmax(self._log_likelihoods()))

    def weights(self) -> np.ndarray:
        """(R,) the repertoires' posterior probabilities given the trials so far (equal prior probabilities):
        the softmax of their GPs' log marginal likelihoods; before any trial, one on ``first_prior``'s."""
        if not self.tested or len(self._priors) == 1:
            return np.eye(len(self._priors))[self._first()]
        ll = self._log_likelihoods()
        w = np.exp(ll - ll.max())
        return w / w.sum()

    def predict(self) -> tuple[np.ndarray, np.ndarray]:
        """(C,) predicted performance on the damaged robot of every candidate (every map cell without
        ``priors``; with them, the specialists of the damages kept too), in trial score units [m over the
        trial], and (C,) its standard deviation in the same units: the repertoire in use's GP, or with
        ``mixture`` the repertoires' GPs weighted by :meth:`weights` (mean and standard deviation of the
        mixture)."""
        if not self.config.mixture or len(self._priors) == 1 or not self.tested:
            mean, std = self._gp().predict()
            return mean * self.trial_duration, std * self.trial_duration
        w = self.weights()
        preds = [self._gp(k).predict() for k in range(len(w))]
        mean = sum(wk * m for wk, (m, _) in zip(w, preds))
        second = sum(wk * (sd * sd + m * m) for wk, (m, sd) in zip(w, preds))
        return mean * self.trial_duration, np.sqrt(np.maximum(second - mean * mean, 0.0)) * self.trial_duration

    def _ask(self) -> np.ndarray:
        mean, std = self.predict()
        ucb = mean + self.config.kappa * std
        if not self.config.retry and len(set(self.tested)) < len(ucb):
            ucb[[self._position[i] for i in set(self.tested)]] = -np.inf
        j = int(np.argmax(ucb))
        i = int(self._rows[j])
        self._last = {"cell": self._cell(i), "row": i, "predicted": float(mean[j]),
                      "descriptor": [round(float(v), 4) for v in self._measures[i]]}
        if i >= self.map.size:  # a specialist of the prior set: the damage it is one of, and its search's
            e = i - self.map.size
            self._last["specialist"] = self._prior_set.labels[int(self._prior_set.gait_damages[e])]
            self._last["searched_on"] = self._prior_set.labels[int(self._prior_set.gait_sources[e])]
        if len(self._priors) > 1:
            self._last["prior"] = self.prior_labels[self.prior_choice]
        if self.left_out and not self.tested:  # the first trial's record says what the run left out
            self._last["left_out"] = list(self.left_out)
        return self._solutions[i][None].copy()

    def episode_duration(self, base: float) -> float:
        if float(base) != self.trial_duration:  # the choice is the same in any units; the reported prediction not
            self.trial_duration = float(base)
            self._last["predicted"] = float(self.predict()[0][self._position[self._last["row"]]])
        return base

    def _tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray, info: dict) -> None:
        row = self._last["row"]
        self.tested.append(row)
        self.measured.append(float(scores[0]))
        self.durations.append(float(info.get("duration", self.trial_duration)))
        self.observed.append(self._own_descriptor(measures, info))
        self._last["measured"] = float(scores[0])
        self.prior_choice = self._choose_prior()
        # the stop's bar: the best performance the intact map's GP (plain IT&E's bar) or the chosen
        # repertoire's GP still predicts
        bar = 0 if self.config.stop_prior == "intact" else self.prior_choice
        self._last["max_predicted"] = self.best_prediction(bar)

    def _own_descriptor(self, measures: np.ndarray, info: dict) -> list[float]:
        """The trial's descriptor: the map's measure's columns of ``measures`` (1, M) (the first D without the
        run's columns); empty when the run measured none."""
        if self._descriptors is None or measures.shape[1] == 0:
            return []
        lo, hi = info.get("measure_columns", {}).get(self.map.measure, (0, self._measures.shape[1]))
        return [float(v) for v in measures[0, lo:hi]]

    def best_prediction(self, prior: int | None = None) -> float:
        """The best performance, in trial score units [m over the trial], that the GP of repertoire ``prior``
        (an index into :attr:`prior_labels`; default: the one in use) predicts after the trials so far: the
        stop's bar is ``alpha`` of it."""
        return float(self._gp(prior).predict()[0].max()) * self.trial_duration

    def generation_metrics(self) -> dict:
        return {k: v for k, v in self._last.items() if k != "row"}

    def stop(self) -> dict:
        if not self.measured:
            return {}
        best = max(self.measured)
        if best > 0 and best >= self.config.alpha * self._last.get("max_predicted", np.inf):
            return {"ite_target": True}
        return {}

    # ------------------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        state = super().state_dict()
        state["own"] = {"tested": list(self.tested), "measured": list(self.measured),
                        "durations": list(self.durations), "observed": [list(o) for o in self.observed],
                        "trial_duration": self.trial_duration,
                        "last": dict(self._last), "map_digest": self.map.digest(), "prior_choice": self.prior_choice,
                        "left_out": list(self.left_out)}
        return state

    def load_state_dict(self, state: dict) -> None:
        own = state.get("own", {})
        super().load_state_dict({**state, "own": {}})
        if own.get("map_digest") != self.map.digest():
            raise ValueError("the checkpoint was made with another map")
        self._ll_key = None  # the trials are replaced: their likelihoods too
        self.tested = [int(i) for i in own["tested"]]
        self.measured = [float(v) for v in own["measured"]]
        self.durations = [float(v) for v in own["durations"]]
        self.observed = [[float(v) for v in o] for o in own.get("observed", [[] for _ in self.tested])]
        self.trial_duration = float(own["trial_duration"])
        self._last = dict(own["last"])
        self.prior_choice = int(own.get("prior_choice", 0))
        if tuple(own.get("left_out", ())) != self.left_out:
            raise ValueError("the checkpoint left out other training damages")
        if not 0 <= self.prior_choice < len(self._priors):
            raise ValueError("the checkpoint was made with another prior set")
