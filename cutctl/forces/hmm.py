"""Two-regime Gaussian HMM of the virtual velocity (hmmlearn), sorted lower / upper.

The virtual velocity of an excision (:mod:`cutctl.forces.maxwell`) switches
between a lower regime L and an upper regime U. Each cut is one sequence
(``lengths``); hmmlearn's EM fits, for K = 2 regimes,

    s_n ~ Markov(startprob, Q),  v_n | s_n = k ~ N(mu_k, sigma_k^2),

with a full covariance per regime, as in the original model. The observations
are 1-D, so each covariance is a 1x1 matrix: hmmlearn's ``"diag"`` code path
computes the very same model and likelihood as ``"full"`` (tests check this)
about 3.5x faster, and is used for the fit.

EM finds a local optimum of the likelihood, and the human trials have several
(see ``robots/force_model.toml``), so the fit is restarted from
``n_restarts`` initialisations and the best log-likelihood kept:

- restart 0: the exact 1-D two-means split of the data for the means (what
  hmmlearn's default k-means initialisation computes, without its cost);
- restart k >= 1: two distinct data values drawn with numpy
  ``default_rng([seed, k])``;
- all: uniform start and transition probabilities and the data variance
  (+ ``min_covar``) for both regimes (hmmlearn's defaults).

Variance floor: hmmlearn 0.3.3 applies ``min_covar`` only when it initialises
the covariances itself (``init_params`` containing ``"c"``), never in the EM
M-step, and this fit initialises them explicitly. The M-step's own
regularisation is hmmlearn's inverse-gamma prior (``covars_prior`` = 1e-2,
``covars_weight`` = 1): sigma_k^2 = (1e-2 + sum_n gamma_nk (v_n - mu_k)^2) /
sum_n gamma_nk, which keeps a variance >= 1e-2 / N_k but no fixed floor. So
``min_covar`` is enforced here after each restart's EM: sigma_k^2 <-
max(sigma_k^2, min_covar), and that restart's log-likelihood is the one of the
clamped model. On the human trials and the robot's profiles (variances
~1e-2..1 in (normalised force / s)^2) the clamp at 1e-6 never acts; it only
matters for a regime that collapses onto (nearly) one value.

The regimes are then sorted by mean (L = lower, U = upper) and the transition
matrix permuted accordingly, so that results do not depend on the labels EM
happened to use.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cutctl.errors import InputError, NotEnoughDataError, SolverError

FloatArray = NDArray[np.float64]
N_REGIMES = 2


@dataclass(frozen=True, eq=False)
class HmmParams:
    """Parameters of a 2-regime Gaussian HMM, regimes sorted (0 = L, 1 = U).

    Attributes:
        v_L: Mean virtual velocity of the lower regime [normalised force / s].
        v_U: Mean virtual velocity of the upper regime (v_L <= v_U).
        var_L: Variance of the lower regime [(normalised force / s)^2]
            (>= ``min_covar`` for a fit).
        var_U: Variance of the upper regime (likewise).
        Q: (2, 2) transition matrix, Q[i, j] = P(s_{n+1} = j | s_n = i), rows sum to 1.
        startprob: (2,) distribution of the first regime of a cut.
    """

    v_L: float
    v_U: float
    var_L: float
    var_U: float
    Q: FloatArray
    startprob: FloatArray

    @property
    def means(self) -> FloatArray:
        """(2,) [v_L, v_U]."""
        return np.array([self.v_L, self.v_U])

    @property
    def variances(self) -> FloatArray:
        """(2,) [var_L, var_U]."""
        return np.array([self.var_L, self.var_U])


@dataclass(frozen=True, eq=False)
class HmmFit(HmmParams):
    """A fitted HMM with its stationary distribution and fit diagnostics.

    Attributes:
        pi: (2,) stationary distribution of Q (pi Q = pi); for a chain without
            any transition (Q = I, every stationary vector qualifies) the
            regimes' share of the data (``occupancy``) is used.
        occupancy: (2,) posterior share of the samples in each regime.
        log_likelihood: Log-likelihood of the data under the fit.
        n_samples: Number of velocity samples fitted.
        n_sequences: Number of sequences (cuts).
        restart: Index of the restart that won.
        n_iter: EM iterations of the winning restart.
        converged: Whether it met the tolerance within ``n_iter``.
        restart_log_likelihoods: Final log-likelihood of every restart.
    """

    pi: FloatArray = field(default_factory=lambda: np.full(N_REGIMES, 0.5))
    occupancy: FloatArray = field(default_factory=lambda: np.full(N_REGIMES, 0.5))
    log_likelihood: float = float("nan")
    n_samples: int = 0
    n_sequences: int = 0
    restart: int = 0
    n_iter: int = 0
    converged: bool = False
    restart_log_likelihoods: tuple[float, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """Plain-JSON view of the fit."""
        return {
            "v_L": self.v_L, "v_U": self.v_U, "var_L": self.var_L, "var_U": self.var_U,
            "Q": self.Q.tolist(), "startprob": self.startprob.tolist(), "pi": self.pi.tolist(),
            "occupancy": self.occupancy.tolist(), "log_likelihood": self.log_likelihood,
            "n_samples": self.n_samples, "n_sequences": self.n_sequences,
            "restart": self.restart, "n_iter": self.n_iter, "converged": self.converged,
            "restart_log_likelihoods": [s if np.isfinite(s) else None
                                        for s in self.restart_log_likelihoods],
        }


def sort_regimes(means: ArrayLike, variances: ArrayLike, transmat: ArrayLike,
                 startprob: ArrayLike) -> HmmParams:
    """Relabel the regimes of any 2-state HMM so that regime 0 has the lower mean.

    Args:
        means: (2,) regime means (any order).
        variances: (2,) regime variances, same order.
        transmat: (2, 2) transition matrix, same order.
        startprob: (2,) start distribution, same order.

    Returns:
        The same model with regimes sorted (Q permuted on rows and columns).
    """
    mu = np.asarray(means, dtype=np.float64).reshape(-1)
    var = np.asarray(variances, dtype=np.float64).reshape(-1)
    A = np.asarray(transmat, dtype=np.float64)
    p0 = np.asarray(startprob, dtype=np.float64).reshape(-1)
    order = np.argsort(mu, kind="stable")
    Q = A[np.ix_(order, order)]
    return HmmParams(v_L=float(mu[order[0]]), v_U=float(mu[order[1]]),
                     var_L=float(var[order[0]]), var_U=float(var[order[1]]),
                     Q=Q, startprob=p0[order])


def stationary_distribution(Q: ArrayLike, fallback: ArrayLike | None = None) -> FloatArray:
    """Stationary distribution pi of a transition matrix: pi Q = pi, sum(pi) = 1.

    Args:
        Q: (K, K) row-stochastic matrix.
        fallback: (K,) distribution returned when pi is not unique (the chain
            splits into closed classes, e.g. Q = I); uniform when None.

    Returns:
        (K,) non-negative vector summing to 1.
    """
    A = np.asarray(Q, dtype=np.float64)
    k = A.shape[0]
    eigenvalues, vectors = np.linalg.eig(A.T)
    order = np.argsort(-eigenvalues.real)
    if k > 1 and abs(eigenvalues[order[1]] - 1.0) < 1e-9:
        # Eigenvalue 1 repeated: no unique stationary distribution.
        base = np.full(k, 1.0 / k) if fallback is None else np.asarray(fallback, float)
        return np.asarray(base / base.sum())
    pi = np.abs(vectors[:, order[0]].real)
    return np.asarray(pi / pi.sum())


def two_means_split(x: ArrayLike) -> FloatArray:
    """Exact 1-D k-means with k = 2: the cluster means of the best threshold split.

    Sorting makes every candidate split a prefix / suffix; the within-cluster
    sum of squares of all N - 1 splits comes from cumulative sums.

    Args:
        x: (N,) values with at least two distinct values.

    Returns:
        (2,) sorted cluster means.
    """
    s = np.sort(np.asarray(x, dtype=np.float64).reshape(-1))
    n = s.size
    csum = np.cumsum(s)
    csq = np.cumsum(s * s)
    left_n = np.arange(1, n)
    left_sum = csum[:-1]
    right_sum = csum[-1] - left_sum
    sse = (csq[:-1] - left_sum**2 / left_n) + (csq[-1] - csq[:-1] - right_sum**2 / (n - left_n))
    j = int(np.argmin(sse))
    return np.array([s[: j + 1].mean(), s[j + 1:].mean()])


def fit_hmm(sequences: Sequence[ArrayLike], n_restarts: int = 10, seed: int = 0,
            n_iter: int = 100, tol: float = 0.01, min_covar: float = 1e-6,
            min_samples: int = 30) -> HmmFit:
    """Fit a 2-regime Gaussian HMM to 1-D sequences, best of several restarts.

    Args:
        sequences: One (N_i,) virtual-velocity array per cut (empty ones are skipped).
        n_restarts: Number of EM initialisations (>= 1).
        seed: Seed of the random initialisations (a non-negative integer).
        n_iter: Largest number of EM iterations per restart.
        tol: EM stops when the log-likelihood gains less than this.
        min_covar: Floor on the regime variances [(normalised force / s)^2]: added to
            the initial variance, and the fitted variances are clamped to it
            after EM (see the module docstring).
        min_samples: Fewest samples (all sequences together) accepted.

    Returns:
        The fit with the highest log-likelihood, regimes sorted.

    Raises:
        InputError: A negative or non-integer ``seed``, or a sequence holds
            non-finite values.
        NotEnoughDataError: Fewer than ``min_samples`` samples, or all equal.
        SolverError: No restart produced a finite likelihood.
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise InputError(f"HMM seed must be a non-negative integer, got {seed!r}")
    arrays = [np.asarray(s, dtype=np.float64).reshape(-1) for s in sequences]
    arrays = [a for a in arrays if a.size > 0]
    n_total = sum(a.size for a in arrays)
    if n_total < min_samples:
        raise NotEnoughDataError(f"virtual velocity has {n_total} samples, at least "
                                 f"{min_samples} are needed to fit the force model's HMM")
    X = np.concatenate(arrays)[:, None]
    if not np.all(np.isfinite(X)):
        raise InputError("virtual velocity has non-finite values")
    distinct = np.unique(X)
    if distinct.size < N_REGIMES:
        raise NotEnoughDataError("virtual velocity is constant: there are no regimes to fit")
    lengths = [a.size for a in arrays]
    variance = float(X.var())
    best: tuple[float, Any, int] | None = None
    scores: list[float] = []
    with _quiet_hmmlearn():
        for k in range(max(1, n_restarts)):
            if k == 0:
                means = two_means_split(X[:, 0])
            else:
                rng = np.random.default_rng([seed, k])
                means = np.sort(rng.choice(distinct, size=N_REGIMES, replace=False))
            model, score = _fit_one(X, lengths, means, variance, n_iter, tol, min_covar)
            scores.append(score)
            if np.isfinite(score) and (best is None or score > best[0]):
                best = (score, model, k)
    if best is None:
        raise SolverError("HMM fit failed: no restart reached a finite log-likelihood")
    score, model, k = best
    params = sort_regimes(model.means_[:, 0], model.covars_[:, 0, 0], model.transmat_,
                          model.startprob_)
    order = np.argsort(model.means_[:, 0], kind="stable")
    with _quiet_hmmlearn():
        occupancy = model.predict_proba(X, lengths).mean(axis=0)[order]
    return HmmFit(
        v_L=params.v_L, v_U=params.v_U, var_L=params.var_L, var_U=params.var_U,
        Q=params.Q, startprob=params.startprob,
        pi=stationary_distribution(params.Q, fallback=occupancy), occupancy=occupancy,
        log_likelihood=float(score), n_samples=n_total, n_sequences=len(arrays), restart=k,
        n_iter=int(model.monitor_.iter), converged=bool(model.monitor_.converged),
        restart_log_likelihoods=tuple(float(s) for s in scores))


def decode(params: HmmParams, sequences: Sequence[ArrayLike]) -> list[NDArray[np.int64]]:
    """Most likely regime of every sample (Viterbi), 0 = L, 1 = U.

    Args:
        params: Sorted HMM parameters (e.g. an :class:`HmmFit`).
        sequences: One (N_i,) virtual-velocity array per cut.

    Returns:
        One (N_i,) int array of regimes per sequence.
    """
    arrays = [np.asarray(s, dtype=np.float64).reshape(-1) for s in sequences]
    sizes = [a.size for a in arrays]
    if sum(sizes) == 0:
        return [np.zeros(0, dtype=np.int64) for _ in arrays]
    model = _model_from_params(params, "log")
    nonempty = [a for a in arrays if a.size]
    with _quiet_hmmlearn():
        _, states = model.decode(np.concatenate(nonempty)[:, None],
                                 [a.size for a in nonempty], algorithm="viterbi")
    out, start = [], 0
    for size in sizes:
        out.append(np.asarray(states[start:start + size], dtype=np.int64))
        start += size
    return out


def sample_velocity(params: HmmParams, n: int,
                    rng: np.random.Generator) -> tuple[FloatArray, NDArray[np.int64]]:
    """Draw one sequence from the HMM (the generator's velocity source).

    Args:
        params: HMM parameters.
        n: Number of samples.
        rng: Random generator.

    Returns:
        ((n,) virtual velocity, (n,) regimes).
    """
    # Inverse-CDF draws: next regime = first j with u < cumsum(Q[state])[j].
    start_cdf = np.cumsum(params.startprob)
    cdf = np.cumsum(params.Q, axis=1)
    u = rng.random(n + 1)
    states = np.empty(n, dtype=np.int64)
    state = min(int(np.searchsorted(start_cdf, u[0] * start_cdf[-1], side="right")),
                N_REGIMES - 1)
    for i in range(n):
        states[i] = state
        row = cdf[state]
        state = min(int(np.searchsorted(row, u[i + 1] * row[-1], side="right")), N_REGIMES - 1)
    velocity = params.means[states] + np.sqrt(params.variances[states]) * rng.standard_normal(n)
    return velocity, states


def _fit_one(X: FloatArray, lengths: list[int], means: FloatArray, variance: float,
             n_iter: int, tol: float, min_covar: float) -> tuple[Any, float]:
    """One EM run from the given means; scaling recursions, log-space if they underflow.

    The fitted variances are clamped to ``min_covar`` before scoring.
    """
    for implementation in ("scaling", "log"):
        model = _hmmlearn_hmm().GaussianHMM(
            n_components=N_REGIMES, covariance_type="diag", min_covar=min_covar,
            n_iter=n_iter, tol=tol, init_params="", params="stmc",
            implementation=implementation)
        model.startprob_ = np.full(N_REGIMES, 1.0 / N_REGIMES)
        model.transmat_ = np.full((N_REGIMES, N_REGIMES), 1.0 / N_REGIMES)
        model.means_ = np.asarray(means, dtype=np.float64).reshape(N_REGIMES, 1)
        model.covars_ = np.full((N_REGIMES, 1), variance + min_covar)
        try:
            model.fit(X, lengths)
            fitted = model.covars_[:, 0, 0]  # (2,) [(normalised force / s)^2]
            model.covars_ = np.maximum(fitted, min_covar).reshape(N_REGIMES, 1)
            score = float(model.score(X, lengths))
        except (ValueError, FloatingPointError, np.linalg.LinAlgError):
            continue
        if np.isfinite(score) and np.all(np.isfinite(model.means_)) \
                and np.all(np.isfinite(model.transmat_)):
            return model, score
    return None, float("nan")


def _model_from_params(params: HmmParams, implementation: str) -> Any:
    """An hmmlearn model holding the given (sorted) parameters."""
    model = _hmmlearn_hmm().GaussianHMM(n_components=N_REGIMES, covariance_type="diag",
                                     init_params="", implementation=implementation)
    model.startprob_ = np.asarray(params.startprob, dtype=np.float64)
    model.transmat_ = np.asarray(params.Q, dtype=np.float64)
    model.means_ = params.means.reshape(N_REGIMES, 1)
    model.covars_ = params.variances.reshape(N_REGIMES, 1)
    return model


def _hmmlearn_hmm() -> Any:
    """``hmmlearn.hmm``, imported on first use (1.1 s with scikit-learn: a process that
    only reads fits, e.g. from the reference cache, never pays it)."""
    from hmmlearn import hmm

    return hmm


@contextlib.contextmanager
def _quiet_hmmlearn() -> Iterator[None]:
    """Silence hmmlearn's per-fit log chatter (e.g. 'Model is not converging')."""
    logger = logging.getLogger("hmmlearn")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)
