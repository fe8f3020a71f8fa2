"""Intelligent Trial and Error (Cully, Clune, Tarapore & Mouret 2015): recover from damage in a few trials.

IT&E's adaptation step (M-BOA) searches a behaviour-performance map built on the intact robot
(:mod:`gaitlab.optimizers.map_elites`) for a gait that still works on the damaged one. A Gaussian process
over the map's descriptors, whose prior mean is the map's performance, predicts every cell's performance
on the damaged robot; each trial plays the gait of the cell with the highest upper confidence bound
``mu + kappa * sigma`` for one episode and updates the GP with the measured score. The search stops when
the best trial reaches ``alpha`` (90 %) of the best predicted performance, or when the run's trial budget
(its generations) is spent.

One generation = one trial = one episode (B = 1). A map built on episodes of ``T_map`` seconds gives, for
trials of ``T`` seconds, a prior of ``objective * T / T_map`` (distance at the map's speed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gaitlab.core.errors import ConfigError
from gaitlab.core.optimizer import Optimizer
from gaitlab.optimizers.gp import MapPriorGP
from gaitlab.optimizers.maps import load_map


@dataclass(frozen=True)
class IteConfig:
    """Options of ``ite``.

    Attributes:
        map: path of the map (``.npz`` or a map-elites run folder); empty: the map shipped with gaitlab.
        alpha: stop once the best trial reaches this share of the best predicted performance.
        kappa: UCB exploration weight.
        length_scale: Matern 5/2 length scale, in descriptor units.
        variance: kernel signal variance [score^2]; noise: observation noise variance [score^2].
        floor: trial scores below it enter the GP as ``floor`` (a flipped robot scores -10 by the
            fitness's convention, but it walked nowhere: as a performance it is 0 m, and a -10 outlier
            would drag down the prediction of every cell around it).
    """

    map: str = ""
    alpha: float = 0.9
    kappa: float = 0.05
    length_scale: float = 0.4
    variance: float = 1.0
    noise: float = 1e-3
    floor: float = 0.0

    def __post_init__(self):
        if not 0 < self.alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {self.alpha}")
        if self.kappa < 0 or not self.length_scale > 0 or not self.variance > 0 or self.noise < 0:
            raise ValueError("kappa and noise must be >= 0, length_scale and variance > 0")


class IntelligentTrialAndError(Optimizer):
    """Map-based Bayesian optimisation (Matern 5/2 GP with the map as prior mean, UCB), one trial a generation."""

    name = "ite"
    Config = IteConfig

    def __init__(self, space, config: Any = None, rng: np.random.Generator | None = None,
                 initial: np.ndarray | None = None):
        super().__init__(space, config, rng=rng, initial=initial)
        self.map = load_map(self.config.map or None)
        if self.map.solutions.shape[1] != space.size:
            raise ConfigError(f"optimizer 'ite': the map {self.map.source!r} holds gaits of {self.map.solutions.shape[1]} "
                              f"parameters ({self.map.controller} {self.map.controller_config}), the run's controller "
                              f"has {space.size}: run with the map's controller and options")
        if self.map.size == 0:
            raise ConfigError(f"optimizer 'ite': the map {self.map.source!r} is empty")
        self.scale = 1.0  # trial length / map episode length, set by episode_duration
        self.tested: list[int] = []
        self.measured: list[float] = []
        self._last: dict = {}

    # ------------------------------------------------------------------------------ the GP
    def _gp(self) -> MapPriorGP:
        c = self.config
        gp = MapPriorGP(self.map.measures, self.map.objectives * self.scale, c.length_scale, c.variance, c.noise)
        for i, v in zip(self.tested, self.measured):
            gp.observe(i, max(v, self.config.floor))
        return gp

    def predict(self) -> tuple[np.ndarray, np.ndarray]:
        """(N,) predicted performance on the damaged robot of every map cell and (N,) its uncertainty."""
        return self._gp().predict()

    def _ask(self) -> np.ndarray:
        mean, std = self.predict()
        i = int(np.argmax(mean + self.config.kappa * std))
        self._last = {"cell": int(self.map.index[i]), "row": i, "predicted": float(mean[i]),
                      "descriptor": [round(float(v), 4) for v in self.map.measures[i]]}
        return self.map.solutions[i][None].copy()

    def episode_duration(self, base: float) -> float:
        scale = float(base) / self.map.duration
        if scale != self.scale:  # the first trial's choice is scale-free (argmax of the prior); its prediction is not
            self.scale = scale
            self._last["predicted"] = float(self.predict()[0][self._last["row"]])
        return base

    def _tell(self, params: np.ndarray, scores: np.ndarray, measures: np.ndarray, info: dict) -> None:
        row = self._last["row"]
        self.tested.append(row)
        self.measured.append(float(scores[0]))
        self._last["measured"] = float(scores[0])
        mean, _ = self.predict()
        self._last["max_predicted"] = float(mean.max())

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
        state["own"] = {"tested": list(self.tested), "measured": list(self.measured), "scale": self.scale,
                        "last": dict(self._last), "map_size": self.map.size}
        return state

    def load_state_dict(self, state: dict) -> None:
        own = state.get("own", {})
        super().load_state_dict({**state, "own": {}})
        if own.get("map_size") != self.map.size:
            raise ValueError("the checkpoint was made with another map")
        self.tested = [int(i) for i in own["tested"]]
        self.measured = [float(v) for v in own["measured"]]
        self.scale = float(own["scale"])
        self._last = dict(own["last"])
