"""A small Gaussian process for map-based Bayesian optimisation (IT&E's M-BOA).

Exact GP regression with a Matern 5/2 kernel and a *prior mean* given per candidate (the map's
performance), as in Cully et al. 2015:

    mu(x)      = m(x) + k(x)^T (K + s_n^2 I)^-1 (y - m(X))
    sigma^2(x) = k(x, x) - k(x)^T (K + s_n^2 I)^-1 k(x)
    k(a, b)    = s_f^2 (1 + sqrt(5) r / l + 5 r^2 / (3 l^2)) exp(-sqrt(5) r / l),  r = |a - b|

A few dozen observations at most: a Cholesky factorisation per update is all it needs (numpy only).
"""

from __future__ import annotations

import numpy as np


def matern52(a: np.ndarray, b: np.ndarray, length_scale: float, variance: float = 1.0) -> np.ndarray:
    """(N, K) Matern 5/2 covariances between the rows of ``a`` (N, D) and ``b`` (K, D)."""
    r = np.sqrt(np.maximum(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1), 0.0)) / length_scale
    s5 = np.sqrt(5.0) * r
    return variance * (1.0 + s5 + 5.0 / 3.0 * r * r) * np.exp(-s5)


class MapPriorGP:
    """GP over descriptors whose prior mean is known at each candidate.

    Args:
        candidates: (N, D) descriptors of the candidates (the map's cells).
        prior: (N,) prior mean at each candidate (the map's performance, scaled to the trial).
        length_scale: kernel length scale l (in descriptor units).
        variance: kernel signal variance s_f^2 [score^2].
        noise: observation noise variance s_n^2 [score^2].
    """

    def __init__(self, candidates: np.ndarray, prior: np.ndarray, length_scale: float = 0.4,
                 variance: float = 1.0, noise: float = 1e-3):
        self.x = np.asarray(candidates, dtype=float)
        self.prior = np.asarray(prior, dtype=float)
        if self.x.ndim != 2 or self.prior.shape != (self.x.shape[0],):
            raise ValueError(f"candidates (N, D) and prior (N,) expected, got {self.x.shape} and {self.prior.shape}")
        if not (length_scale > 0 and variance > 0 and noise >= 0):
            raise ValueError("length_scale and variance must be > 0, noise >= 0")
        self.length_scale, self.variance, self.noise = float(length_scale), float(variance), float(noise)
        self.observed: list[int] = []
        self.values: list[float] = []

    def observe(self, i: int, value: float) -> None:
        """Record the measured ``value`` of candidate ``i``."""
        self.observed.append(int(i))
        self.values.append(float(value))

    def _factor(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, n) Cholesky factor of K + s_n^2 I at the n observations, (n,) residuals y - m(X) and (n,)
        alpha = (K + s_n^2 I)^-1 (y - m(X))."""
        xo = self.x[self.observed]
        kxx = matern52(xo, xo, self.length_scale, self.variance) + self.noise * np.eye(len(xo))
        chol = np.linalg.cholesky(kxx + 1e-12 * np.eye(len(xo)))
        resid = np.asarray(self.values) - self.prior[self.observed]
        alpha = np.linalg.solve(chol.T, np.linalg.solve(chol, resid))
        return chol, resid, alpha

    def log_likelihood(self) -> float:
        """log p(y | X, prior): the GP's log marginal likelihood of the observations under this prior mean,
        ``-r^T (K + s_n^2 I)^-1 r / 2 - log|K + s_n^2 I| / 2 - n log(2 pi) / 2`` with r = y - m(X); 0 with no
        observation. Of several priors over the same observations, the likeliest explains them best
        (Pautrat et al. 2018)."""
        if not self.observed:
            return 0.0
        chol, resid, alpha = self._factor()
        n = len(self.observed)
        return float(-0.5 * resid @ alpha - np.log(np.diag(chol)).sum() - 0.5 * n * np.log(2 * np.pi))

    def predict(self) -> tuple[np.ndarray, np.ndarray]:
        """(N,) posterior mean and (N,) standard deviation at every candidate."""
        if not self.observed:
            return self.prior.copy(), np.full(len(self.prior), np.sqrt(self.variance))
        xo = self.x[self.observed]
        chol, _resid, alpha = self._factor()
        kx = matern52(self.x, xo, self.length_scale, self.variance)  # (N, n)
        mean = self.prior + kx @ alpha
        v = np.linalg.solve(chol, kx.T)  # (n, N)
        var = np.maximum(self.variance - (v * v).sum(0), 0.0)
        return mean, np.sqrt(var)
