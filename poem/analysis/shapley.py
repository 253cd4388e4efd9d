"""Shapley values of cooperative games: exact enumeration and budgeted sampling estimators.

Paper §3.2 and Appendix 8: the players are the n = 25 body-parameter changes that turn the
unevolved body b into the evolved body b', and the characteristic function v(S) is the win
probability of the hybrid body b(S) (with the evolved controller) against a fixed baseline
agent, itself estimated from m matches. The Shapley value (Shapley, 1953) is

    φ_i(v) = 1/n! Σ_π [v(S_π(i) ∪ {i}) − v(S_π(i))]
           = Σ_{S ⊆ N∖{i}} |S|! (n − |S| − 1)! / n! · [v(S ∪ {i}) − v(S)],

and the paper approximates it by sampling permutations (Bachrach et al., 2010).

Conventions used throughout:

* A coalition is a boolean row of shape (n_players,); ``row[i]`` is True when player i is in.
* ``value_fn`` maps a batch of coalitions, shape (k, n_players) bool, to their values, shape
  (k,) float. It is always called with batches (all rows of all sampled permutations at once,
  unless ``max_batch_rows`` caps the rows per call), never one coalition at a time.
* ``budget`` caps the number of coalition rows passed to ``value_fn``, counting v(∅) and v(N),
  which are evaluated once (in the first batch) and reused by every sample.

Estimators (``estimate_shapley``):

* ``"permutation"``: Monte Carlo over uniformly random permutations (Castro, Gómez & Tejada,
  2009, "Polynomial calculation of the Shapley value based on sampling", Comput. Oper. Res.
  36(5); the sampling approach of Bachrach et al., 2010, "Approximating power indices:
  theoretical and empirical analysis", Auton. Agents Multi-Agent Syst. 20(2)). Each permutation
  costs n − 1 new rows (its proper non-empty prefixes).
* ``"antithetic"``: each sampled permutation is paired with its reverse, and the pair's mean
  marginal vector is one sample (Mitchell, Cooper, Frank & Holmes, 2022, "Sampling permutations
  for Shapley value estimation", JMLR 23; Illés & Kerényi, 2019). The reverse visits every
  player's complementary position, which cancels much of the variance from where a player sits
  in the order. Each pair costs 2(n − 1) rows.
* ``"kernel"``: paired KernelSHAP (Lundberg & Lee, 2017, "A unified approach to interpreting
  model predictions", NeurIPS; Covert & Lee, 2021, "Improving KernelSHAP: practical Shapley value
  estimation using linear regression", AISTATS). Coalitions z are drawn from the Shapley kernel
  distribution p(z) ∝ (n − 1) / (C(n, |z|) |z| (n − |z|)), 0 < |z| < n, each with its complement,
  and φ solves the least-squares problem min_β βᵀÂβ − 2b̂ᵀβ subject to 1ᵀβ = v(N) − v(∅)
  (efficiency enforced exactly). Each pair costs 2 rows.

Standard errors are honest sampling standard errors of the returned estimate:

* permutation / antithetic: the sample standard deviation of the i.i.d. per-permutation
  (per-pair) marginal vectors over √(number of samples);
* kernel: a delete-a-group jackknife over the i.i.d. coalition/complement pairs (the
  estimator is a smooth function of the means Â, b̂, so the jackknife is consistent; it is
  conservative when the number of pairs is only a few times n).

Like any sample-variance error bar, these need enough samples: with fewer than ~10 samples a
rare large marginal contribution may be unobserved, giving a stderr that is too small (even 0).
``ShapleyResult.interval`` uses Student-t quantiles on ``dof`` degrees of freedom.

With a noisy ``value_fn`` (win rates from m matches) the noise of every sampled row is part of
the sample variance and so of ``stderr``. The noise of the two cached values v(∅) and v(N) is
not: it is one draw shared by all samples (it shifts the estimates by O(σ/n) per player, and the
sum Σφ_i by exactly the noise of v(N) − v(∅)); pass ``noise_std`` to ``estimate_shapley`` to
include it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, MutableMapping
from dataclasses import dataclass

import numpy as np
from scipy import stats as scipy_stats

from poem.errors import UserError

ValueFn = Callable[[np.ndarray], np.ndarray]
"""Maps coalitions, shape (k, n_players) bool, to values, shape (k,) float."""

METHODS: tuple[str, ...] = ("permutation", "antithetic", "kernel")
"""The estimator names accepted by ``estimate_shapley``."""

MAX_EXACT_PLAYERS = 20
"""``exact_shapley`` enumerates 2**n coalitions; 2**20 ≈ 10⁶ rows is the most it will do."""

KERNEL_JACKKNIFE_GROUPS = 100
"""The kernel stderr is a delete-a-group jackknife over at most this many groups of pairs."""


# --------------------------------------------------------------------------------------------
# Result container
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class ShapleyResult:
    """An estimate of the Shapley values of an n-player game.

    Attributes:
        values: φ̂, shape (n_players,). Σ values == value_full − value_empty (efficiency) for
            every method.
        stderr: the standard error of each entry of ``values``, shape (n_players,). ``inf`` when
            only one sample was drawn (no variance estimate is possible); 0 where the estimate
            cannot vary (e.g. a null player under permutation sampling).
        n_evaluations: the number of coalition rows passed to ``value_fn`` (≤ budget).
        method: the estimator, one of ``METHODS``.
        n_samples: the number of i.i.d. samples the mean/regression is over: permutations for
            ``"permutation"``, permutation/reverse pairs for ``"antithetic"``, coalition/complement
            pairs for ``"kernel"``.
        value_empty: v(∅) as returned by ``value_fn``.
        value_full: v(N) as returned by ``value_fn``.
    """

    values: np.ndarray
    stderr: np.ndarray
    n_evaluations: int
    method: str
    n_samples: int
    value_empty: float
    value_full: float

    def __post_init__(self) -> None:
        # Frozen means frozen: the arrays are read-only copies.
        for name in ("values", "stderr"):
            arr = np.array(getattr(self, name), dtype=np.float64)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_players(self) -> int:
        """The number of players n."""
        return int(self.values.shape[0])

    def ranking(self) -> np.ndarray:
        """Player indices by descending Shapley value, shape (n_players,) int.

        Ties keep ascending player order (stable sort), so the ranking is deterministic.
        """
        return np.argsort(-self.values, kind="stable")

    @property
    def dof(self) -> int:
        """Degrees of freedom of the variance estimate behind ``stderr`` (0 when there is none).

        n_samples − 1 for the permutation estimators; G − 1 for the kernel jackknife over
        G = min(n_samples, ``KERNEL_JACKKNIFE_GROUPS``) groups.
        """
        if self.method == "kernel":
            return max(min(self.n_samples, KERNEL_JACKKNIFE_GROUPS) - 1, 0)
        return max(self.n_samples - 1, 0)

    def interval(self, confidence: float = 0.95) -> tuple[np.ndarray, np.ndarray]:
        """Two-sided confidence bounds (low, high), each shape (n_players,).

        values ∓ q·stderr with q the Student-t quantile on ``dof`` degrees of freedom (so small
        samples get wider intervals than ±1.96·stderr; the two agree for dof ≳ 30). Infinite
        when dof is 0.
        """
        if not 0.0 < confidence < 1.0:
            raise UserError(f"confidence must be in (0, 1), got {confidence!r}")
        if self.dof < 1:
            q = np.inf
        else:
            q = float(scipy_stats.t.ppf(0.5 + confidence / 2.0, self.dof))
        with np.errstate(invalid="ignore"):  # inf · 0 for an exactly known entry
            half = np.where(self.stderr == 0.0, 0.0, q * self.stderr)
        return self.values - half, self.values + half


# --------------------------------------------------------------------------------------------
# Calling value_fn
# --------------------------------------------------------------------------------------------


def _check_n_players(n_players: object) -> int:
    if isinstance(n_players, bool) or not isinstance(n_players, int | np.integer):
        raise ValueError(f"n_players must be an int, got {n_players!r}")
    if n_players < 1:
        raise ValueError(f"n_players must be >= 1, got {n_players}")
    return int(n_players)


def _check_max_batch_rows(max_batch_rows: int | None) -> None:
    if max_batch_rows is None:
        return
    if isinstance(max_batch_rows, bool) or not isinstance(max_batch_rows, int | np.integer):
        raise ValueError(f"max_batch_rows must be an int or None, got {max_batch_rows!r}")
    if max_batch_rows < 1:
        raise ValueError(f"max_batch_rows must be >= 1 or None, got {max_batch_rows}")


def _call_value_fn(value_fn: ValueFn, coalitions: np.ndarray) -> np.ndarray:
    """One call of value_fn on coalitions (k, n) bool → values (k,) float64, validated."""
    k = coalitions.shape[0]
    out = value_fn(coalitions)
    try:
        values = np.asarray(out, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(
            f"value_fn must return {k} real numbers for a batch of shape {coalitions.shape}, "
            f"got an object of type {type(out).__name__}"
        ) from err
    if values.shape != (k,):
        raise ValueError(
            f"value_fn returned shape {values.shape} for a batch of shape {coalitions.shape}; "
            f"expected shape ({k},)"
        )
    bad = ~np.isfinite(values)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"value_fn returned {int(bad.sum())} non-finite value(s) (NaN or inf) for a batch of "
            f"{k} coalitions; first at row {first}: coalition "
            f"{np.flatnonzero(coalitions[first]).tolist()} -> {values[first]!r}"
        )
    return values


def _evaluate(value_fn: ValueFn, coalitions: np.ndarray, max_batch_rows: int | None) -> np.ndarray:
    """value_fn over all rows of coalitions (k, n), in as few calls as max_batch_rows allows."""
    k = coalitions.shape[0]
    if max_batch_rows is None or k <= max_batch_rows:
        return _call_value_fn(value_fn, coalitions)
    parts = [
        _call_value_fn(value_fn, coalitions[start : start + max_batch_rows])
        for start in range(0, k, max_batch_rows)
    ]
    return np.concatenate(parts)


# --------------------------------------------------------------------------------------------
# Exact Shapley values
# --------------------------------------------------------------------------------------------


def all_coalitions(n_players: int) -> np.ndarray:
    """All 2**n coalitions, shape (2**n, n) bool; row r contains player j iff bit j of r is set.

    So row 0 is ∅, row 2**n − 1 is N, and row (r | 1 << i) is row r with player i added.
    """
    n = _check_n_players(n_players)
    if n > MAX_EXACT_PLAYERS:
        raise ValueError(
            f"all_coalitions: n_players={n} exceeds the limit of {MAX_EXACT_PLAYERS} players "
            f"(2**{n} coalitions)"
        )
    masks = np.arange(1 << n, dtype=np.uint32)
    rows = np.empty((1 << n, n), dtype=bool)
    for j in range(n):  # column by column: no (2**n, n) integer temporary
        rows[:, j] = (masks >> np.uint32(j)) & np.uint32(1)
    return rows


def exact_shapley(
    value_fn: ValueFn, n_players: int, *, max_batch_rows: int | None = None
) -> np.ndarray:
    """Exact Shapley values by enumerating all 2**n coalitions (Shapley, 1953; paper §2, App. 8).

    φ_i = Σ_{S ⊆ N∖{i}} |S|! (n − |S| − 1)! / n! · [v(S ∪ {i}) − v(S)].

    Args:
        value_fn: coalitions (k, n_players) bool → values (k,) float. Called once with all
            2**n coalitions (ordered as ``all_coalitions``), or in chunks of ``max_batch_rows``.
        n_players: n, 1 ≤ n ≤ ``MAX_EXACT_PLAYERS`` (= 20).
        max_batch_rows: the most rows per call of ``value_fn``; None for a single call.

    Returns:
        φ, shape (n_players,) float64.

    Raises:
        ValueError: n_players outside [1, 20]; value_fn returning the wrong shape or non-finite
            values.
    """
    n = _check_n_players(n_players)
    if n > MAX_EXACT_PLAYERS:
        raise ValueError(
            f"exact_shapley: n_players={n} exceeds the limit of {MAX_EXACT_PLAYERS} players "
            f"(it evaluates all 2**n coalitions); use estimate_shapley instead"
        )
    _check_max_batch_rows(max_batch_rows)
    coalitions = all_coalitions(n)
    v = _evaluate(value_fn, coalitions, max_batch_rows)  # (2**n,)
    size = coalitions.sum(axis=1)  # (2**n,) |S|
    # weight[s] = s! (n − s − 1)! / n! = 1 / (n · C(n − 1, s)), s = 0 … n − 1.
    weight = np.array([1.0 / (n * math.comb(n - 1, s)) for s in range(n)])
    masks = np.arange(1 << n, dtype=np.int64)
    phi = np.empty(n)
    for i in range(n):
        without_i = masks[~coalitions[:, i]]  # coalitions S with i ∉ S, (2**(n−1),)
        delta = v[without_i | (1 << i)] - v[without_i]
        phi[i] = np.dot(weight[size[without_i]], delta)
    return phi


# --------------------------------------------------------------------------------------------
# Sampling estimators
# --------------------------------------------------------------------------------------------


def _sample_ranks(rng: np.random.Generator, n_perms: int, n: int) -> np.ndarray:
    """Uniform random permutations as ranks, shape (n_perms, n): ranks[p, i] = position of i."""
    # The inverse of a uniform permutation is uniform, so a permuted arange serves as ranks.
    return rng.permuted(np.tile(np.arange(n), (n_perms, 1)), axis=1)


def _prefix_rows(ranks: np.ndarray) -> np.ndarray:
    """The proper non-empty prefixes of each permutation, shape (n_perms · (n − 1), n) bool.

    Rows p·(n − 1) … p·(n − 1) + n − 2 are the prefixes of sizes 1 … n − 1 of permutation p.
    """
    n_perms, n = ranks.shape
    sizes = np.arange(1, n)
    return (ranks[:, None, :] < sizes[None, :, None]).reshape(n_perms * (n - 1), n)


def _prefix_marginals(
    ranks: np.ndarray, v_prefix: np.ndarray, v_empty: float, v_full: float
) -> np.ndarray:
    """Per-permutation marginal vectors Δ_i^π, shape (n_perms, n).

    Args:
        ranks: (n_perms, n) positions of the players in each permutation.
        v_prefix: (n_perms, n − 1) values of the prefixes of sizes 1 … n − 1.
        v_empty, v_full: v(∅) and v(N).
    """
    n_perms = ranks.shape[0]
    chain = np.concatenate(
        [np.full((n_perms, 1), v_empty), v_prefix, np.full((n_perms, 1), v_full)], axis=1
    )  # (n_perms, n + 1): v of the prefixes of sizes 0 … n
    delta_by_position = np.diff(chain, axis=1)  # (n_perms, n)
    return np.take_along_axis(delta_by_position, ranks, axis=1)


def _mean_and_stderr(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error of i.i.d. sample vectors, samples shape (m, n)."""
    m = samples.shape[0]
    mean = samples.mean(axis=0)
    if m < 2:
        return mean, np.full(samples.shape[1], np.inf)
    return mean, samples.std(axis=0, ddof=1) / math.sqrt(m)


def shapley_kernel_size_probs(n_players: int) -> np.ndarray:
    """P(|z| = s) under the Shapley kernel for s = 1 … n − 1, shape (n − 1,).

    The kernel weight of a coalition of size s is (n − 1) / (C(n, s) s (n − s)) (Lundberg & Lee,
    2017, Theorem 2); summed over the C(n, s) coalitions of that size it is ∝ 1 / (s (n − s)).
    """
    n = _check_n_players(n_players)
    if n < 2:
        raise ValueError(f"the Shapley kernel needs n_players >= 2, got {n}")
    s = np.arange(1, n, dtype=np.float64)
    w = 1.0 / (s * (n - s))
    return w / w.sum()


def _solve_kernel_kkt(a_hat: np.ndarray, b_hat: np.ndarray, total: float) -> np.ndarray:
    """β solving [[Â, 1], [1ᵀ, 0]] [β; μ] = [b̂; total]; Â (..., n, n), b̂ (..., n) → (..., n)."""
    n = a_hat.shape[-1]
    kkt = np.zeros(a_hat.shape[:-2] + (n + 1, n + 1))
    kkt[..., :n, :n] = a_hat
    kkt[..., :n, n] = 1.0
    kkt[..., n, :n] = 1.0
    rhs = np.concatenate([b_hat, np.full(b_hat.shape[:-1] + (1,), total)], axis=-1)
    beta = np.linalg.solve(kkt, rhs[..., None])[..., :n, 0]
    # Re-impose efficiency exactly against float round-off (a shift along 1 of size ~1e-16).
    return beta + (total - beta.sum(axis=-1, keepdims=True)) / n


def _kernel_estimate(
    z: np.ndarray,
    v_z: np.ndarray,
    v_zc: np.ndarray,
    v_empty: float,
    v_full: float,
    endpoint_var: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Paired KernelSHAP with exact efficiency and a jackknife standard error.

    Covert & Lee (2021): with Â = mean of (z zᵀ + z̄ z̄ᵀ)/2 and
    b̂ = mean of (z (v(z) − v(∅)) + z̄ (v(z̄) − v(∅)))/2 over the m i.i.d. pairs (z, z̄ = ¬z),
    β solves the KKT system [[Â, 1], [1ᵀ, 0]] [β; μ] = [b̂; v(N) − v(∅)].

    The standard error is the delete-a-group jackknife (Efron & Stein, 1981; Shao & Tu, 1995):
    the pairs are split into G = min(m, ``KERNEL_JACKKNIFE_GROUPS``) groups, β is re-solved
    without each group (Â, b̂ downdated), and Var β̂ ≈ (G − 1)/G Σ_g (β_{−g} − β̄)². It accounts
    for the noise of Â as well as b̂. Unlike the delta method (sandwich), which under-covers
    when m is only a few times n (Â far from its limit), it is conservative there (≈ 1.5× the
    actual error at m ≈ 2n, 25 players) and accurate for m ≫ n.

    With ``endpoint_var`` = σ² > 0 (noisy v(∅), v(N)), Var β̂_i gains 2σ² q_i², where
    q = ∂β/∂v(N) = −∂β/∂v(∅) is the last column of the KKT inverse (a shift of v(∅) moves b̂
    along 1, which the constrained solution ignores).

    Args:
        z: (m, n) bool sampled coalitions; their complements are ~z.
        v_z, v_zc: (m,) values of z and of ~z.
        v_empty, v_full: v(∅), v(N).
        endpoint_var: the noise variance of each of v(∅), v(N) (0: exact).

    Returns:
        (β, stderr), each shape (n,).
    """
    m, n = z.shape
    total = v_full - v_empty
    zf = z.astype(np.float64)
    zc = 1.0 - zf
    y = v_z - v_empty
    yc = v_zc - v_empty
    n_groups = min(m, KERNEL_JACKKNIFE_GROUPS)
    group = np.arange(m) % n_groups  # pairs are i.i.d., so any fixed split is a random split
    a_group = np.empty((n_groups, n, n))  # Σ over the group's pairs of z zᵀ + z̄ z̄ᵀ
    b_group = np.empty((n_groups, n))
    for g in range(n_groups):
        zg, zcg = zf[group == g], zc[group == g]
        a_group[g] = zg.T @ zg + zcg.T @ zcg
        b_group[g] = zg.T @ y[group == g] + zcg.T @ yc[group == g]
    a_sum, b_sum = a_group.sum(axis=0), b_group.sum(axis=0)
    a_hat, b_hat = a_sum / (2.0 * m), b_sum / (2.0 * m)
    kkt = np.zeros((n + 1, n + 1))
    kkt[:n, :n] = a_hat
    kkt[:n, n] = 1.0
    kkt[n, :n] = 1.0
    if np.linalg.cond(kkt) > 1e10:
        raise ValueError(
            f"method='kernel': the {m} sampled coalition pairs do not determine the Shapley "
            f"values of {n} players (singular regression); increase budget (need well over "
            f"{n} pairs, i.e. budget > {2 * n + 2})"
        )
    beta = _solve_kernel_kkt(a_hat, b_hat, total)
    unit = np.zeros(n + 1)
    unit[n] = 1.0
    endpoint_term = 2.0 * endpoint_var * np.linalg.solve(kkt, unit)[:n] ** 2  # (n,)
    if n_groups < 2:
        return beta, np.full(n, np.inf)
    n_kept = 2.0 * (m - np.bincount(group, minlength=n_groups))  # (G,) rows left per replicate
    try:
        beta_loo = _solve_kernel_kkt(
            (a_sum - a_group) / n_kept[:, None, None],
            (b_sum - b_group) / n_kept[:, None],
            total,
        )  # (G, n)
    except np.linalg.LinAlgError:  # a replicate is singular: no finite error bar is honest
        return beta, np.full(n, np.inf)
    var = (n_groups - 1) / n_groups * ((beta_loo - beta_loo.mean(axis=0)) ** 2).sum(axis=0)
    return beta, np.sqrt(var + endpoint_term)


def _min_budget(method: str, n: int) -> int:
    if n == 1:
        return 2
    per_sample = {"permutation": n - 1, "antithetic": 2 * (n - 1), "kernel": 2}[method]
    return 2 + per_sample


def estimate_shapley(
    value_fn: ValueFn,
    n_players: int,
    budget: int = 5000,
    method: str = "antithetic",
    seed: int | np.random.Generator = 0,
    *,
    max_batch_rows: int | None = None,
    noise_std: float | None = None,
) -> ShapleyResult:
    """Estimate Shapley values from at most ``budget`` coalition evaluations (paper §3.2, App. 8).

    The paper uses permutation sampling (Bachrach et al., 2010) on its 25-player body-change
    game; see the module docstring for the three estimators and their standard errors.

    Cost in rows of ``value_fn``: 2 (v(∅), v(N), evaluated once) plus
    ``"permutation"``: n − 1 per permutation; ``"antithetic"``: 2(n − 1) per pair;
    ``"kernel"``: 2 per coalition/complement pair. As many samples as fit in the budget are
    drawn, so n_evaluations = 2 + n_samples · cost ≤ budget.

    Args:
        value_fn: coalitions (k, n_players) bool → values (k,) float. Called with all rows at
            once (v(∅) and v(N) are rows 0 and 1 of the first call), or in chunks of at most
            ``max_batch_rows`` rows.
        n_players: n ≥ 1.
        budget: the most coalition rows to evaluate, including v(∅) and v(N).
        method: ``"permutation"``, ``"antithetic"`` or ``"kernel"``.
        seed: an int seed (or a ``np.random.Generator``, which is advanced). The same int seed
            gives the same result.
        max_batch_rows: the most rows per call of ``value_fn``; None for a single call.
        noise_std: for a noisy ``value_fn``, the standard deviation of one evaluation of v(∅)
            and of v(N) (for win rates from m matches, √(v(1 − v)/m) ≤ 0.5/√m). The noise of
            the sampled rows is already in the sample variance, but v(∅) and v(N) are drawn
            once and shared by all samples; with ``noise_std`` the stderr adds their
            contribution (the estimate is linear in them: Var += σ²(c_∅,i² + c_N,i²)). None
            (default) treats v(∅) and v(N) as exact.

    Returns:
        A ``ShapleyResult`` with values (n,), stderr (n,), n_evaluations, method, n_samples.

    Raises:
        ValueError: unknown method; budget too small for one sample of the method; bad
            n_players or max_batch_rows; value_fn returning the wrong shape or non-finite values;
            (kernel) a singular regression at a tiny budget; noise_std negative or not finite.
    """
    n = _check_n_players(n_players)
    if method not in METHODS:
        raise UserError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if isinstance(budget, bool) or not isinstance(budget, int | np.integer):
        raise UserError(f"budget must be an int, got {budget!r}")
    _check_max_batch_rows(max_batch_rows)
    if noise_std is not None and not (np.isfinite(noise_std) and noise_std >= 0.0):
        raise UserError(f"noise_std must be a finite number >= 0 or None, got {noise_std!r}")
    endpoint_var = 0.0 if noise_std is None else float(noise_std) ** 2
    need = _min_budget(method, n)
    if budget < need:
        what = {
            "permutation": f"one permutation of {n - 1} rows",
            "antithetic": f"one permutation/reverse pair of {2 * (n - 1)} rows",
            "kernel": "one coalition/complement pair of 2 rows",
        }[method]
        raise UserError(
            f"budget={budget} is too small for method={method!r} with n_players={n}: need at "
            f"least {need} rows (v(∅), v(N) and {what if n > 1 else 'nothing else'})"
        )
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)

    ends = np.zeros((2, n), dtype=bool)
    ends[1] = True  # row 0: ∅, row 1: N

    if n == 1:  # φ_1 = v(N) − v(∅), no sampling needed.
        v_ends = _evaluate(value_fn, ends, max_batch_rows)
        return ShapleyResult(
            values=np.array([v_ends[1] - v_ends[0]]),
            stderr=np.full(1, math.sqrt(2.0 * endpoint_var)),
            n_evaluations=2,
            method=method,
            n_samples=0,
            value_empty=float(v_ends[0]),
            value_full=float(v_ends[1]),
        )

    if method == "kernel":
        n_samples = (budget - 2) // 2
        sizes = rng.choice(np.arange(1, n), size=n_samples, p=shapley_kernel_size_probs(n))
        z = _sample_ranks(rng, n_samples, n) < sizes[:, None]  # uniform subset of each size
        values = _evaluate(value_fn, np.concatenate([ends, z, ~z]), max_batch_rows)
        v_empty, v_full = float(values[0]), float(values[1])
        phi, stderr = _kernel_estimate(
            z, values[2 : 2 + n_samples], values[2 + n_samples :], v_empty, v_full, endpoint_var
        )
    else:
        per_perm = n - 1
        if method == "permutation":
            n_samples = (budget - 2) // per_perm
            ranks = _sample_ranks(rng, n_samples, n)
        else:  # antithetic: permutations 0 … m−1 and their reverses m … 2m−1
            n_samples = (budget - 2) // (2 * per_perm)
            forward = _sample_ranks(rng, n_samples, n)
            ranks = np.concatenate([forward, n - 1 - forward])
        values = _evaluate(value_fn, np.concatenate([ends, _prefix_rows(ranks)]), max_batch_rows)
        v_empty, v_full = float(values[0]), float(values[1])
        marginals = _prefix_marginals(
            ranks, values[2:].reshape(ranks.shape[0], per_perm), v_empty, v_full
        )
        if method == "antithetic":
            marginals = 0.5 * (marginals[:n_samples] + marginals[n_samples:])
        phi, stderr = _mean_and_stderr(marginals)
        if endpoint_var > 0.0:
            # φ̂_i = … − v(∅)·P̂(i first) + v(N)·P̂(i last), over all sampled permutations.
            first = (ranks == 0).mean(axis=0)
            last = (ranks == n - 1).mean(axis=0)
            stderr = np.sqrt(stderr**2 + endpoint_var * (first**2 + last**2))

    return ShapleyResult(
        values=phi,
        stderr=stderr,
        n_evaluations=int(values.shape[0]),
        method=method,
        n_samples=int(n_samples),
        value_empty=v_empty,
        value_full=v_full,
    )


# --------------------------------------------------------------------------------------------
# Memoisation
# --------------------------------------------------------------------------------------------


def coalition_keys(coalitions: np.ndarray) -> list[str]:
    """Stable string keys for coalitions (k, n) bool: "0110…" with character j for player j.

    Strings (not bytes) so that any dict-like store works, including ``shelve``.
    """
    rows = np.ascontiguousarray(coalitions, dtype=np.uint8) + np.uint8(ord("0"))
    n = rows.shape[1]
    return [key.decode("ascii") for key in rows.view(f"S{n}").ravel()]


class CachedValueFn:
    """A memoising ``value_fn``: every distinct coalition is evaluated at most once.

    Rows already in the cache are answered from it; the remaining distinct rows are passed to
    the wrapped ``value_fn`` in one batch per call. The cache is any ``MutableMapping[str,
    float]`` keyed by ``coalition_keys`` (default a new dict), so a persistent store (e.g.
    ``shelve.open(path)`` or a store adapter) can be plugged in to reuse evaluations across
    runs.

    This is the impure shell around a value function: it holds state and counts work. Note that
    memoising a *noisy* value function makes repeated rows share one noise draw (the estimators'
    stderr then treats them as independent, which is slightly optimistic for tiny n where rows
    repeat; for n = 25 repeats are rare).

    Attributes:
        n_calls: calls of the wrapper.
        n_rows_requested: rows passed to the wrapper.
        n_rows_evaluated: rows passed on to the wrapped value_fn (cache misses).
    """

    def __init__(
        self,
        value_fn: ValueFn,
        n_players: int,
        cache: MutableMapping[str, float] | None = None,
    ) -> None:
        self.value_fn = value_fn
        self.n_players = _check_n_players(n_players)
        self.cache: MutableMapping[str, float] = {} if cache is None else cache
        self.n_calls = 0
        self.n_rows_requested = 0
        self.n_rows_evaluated = 0

    def __call__(self, coalitions: np.ndarray) -> np.ndarray:
        """Values of coalitions (k, n_players) bool → (k,) float64."""
        rows = np.asarray(coalitions)
        if rows.ndim != 2 or rows.shape[1] != self.n_players:
            raise ValueError(f"coalitions must have shape (k, {self.n_players}), got {rows.shape}")
        if rows.dtype != bool:
            if not np.isin(rows, (0, 1)).all():
                raise ValueError("coalitions must be boolean (or 0/1) arrays")
            rows = rows.astype(bool)
        self.n_calls += 1
        self.n_rows_requested += rows.shape[0]
        keys = coalition_keys(rows)
        missing: dict[str, int] = {}  # key → first row index, in order of appearance
        for idx, key in enumerate(keys):
            if key not in missing and key not in self.cache:
                missing[key] = idx
        if missing:
            new_rows = rows[list(missing.values())]
            new_values = _call_value_fn(self.value_fn, new_rows)
            self.n_rows_evaluated += new_rows.shape[0]
            for key, value in zip(missing, new_values, strict=True):
                self.cache[key] = float(value)
        return np.array([self.cache[key] for key in keys], dtype=np.float64)
