"""Retrace targets for continuous actions (Munos et al., 2016; paper §2.1.1).

"Safe and Efficient Off-Policy Reinforcement Learning", R. Munos, T. Stepleton, A. Harutyunyan,
M. G. Bellemare, NeurIPS 2016 (https://arxiv.org/abs/1606.02647), eq. (3)::

    R Q(x_s, a_s) = Q(x_s, a_s) + Σ_{t≥s} (Π_{i=s}^{t-1} γ_i) (Π_{j=s+1}^{t} c_j)
                                         · [r_t + γ_t V(x_{t+1}) − Q(x_t, a_t)]

with traces ``c_j = λ min(1, π(a_j|x_j) / μ(a_j|x_j))`` and ``V(x) = E_{a~π} Q(x, a)``.

The functions here take ONE unbatched sequence (rlax convention and argument names); batch them
with ``jax.vmap``. For a window of ``K`` transitions (``K + 1`` time steps ``0..K``):

============  ==========  ================================================================
argument      times       meaning
============  ==========  ================================================================
``q_tm1``     0 … K-1     Q(x_t, a_t) being trained (online critic, behaviour actions)
``q_t``       1 … K-1     Q(x_t, a_t) used in the correction terms (target critic)
``v_t``       1 … K       V(x_t) = E_π Q(x_t, ·) under the target policy
``r_t``       1 … K       reward received on the transition into time t
``discount_t``1 … K       γ·(0 if the episode terminated on the transition into t, else 1)
``log_rhos``  1 … K-1     log π(a_t|x_t) − log μ(a_t|x_t)
``lambda_``   1 … K-1     scalar, or a per-step vector (see episode boundaries below)
============  ==========  ================================================================

Episode boundaries
    * **Termination** on the transition into time t: ``discount_t = 0``. Nothing after t reaches
      the targets before t (the trace product and the discount product are both cut).
    * **Truncation** (time limit) with the final observation ``x_t``: the discount stays γ (the
      target bootstraps from ``V(x_t)``), and the *trace* must be cut at ``t`` because no action
      of the episode follows ``x_t``. Pass ``lambda_`` as a vector that is 0 at that time
      (``lambda_ = λ · mask[1:K]``, where ``mask[t]`` is False for an episode's final observation
      and for padding — the replay's ``Batch.mask``). The same cut also separates a following
      episode in the window: the "transition" from the final observation to the next episode's
      first observation is not a real transition; its own target is meaningless and must be
      masked out of the loss (``mask[t] = False``).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def _check(name: str, x: jnp.ndarray, shape: tuple[int, ...]) -> None:
    if tuple(x.shape) != shape:
        raise ValueError(f"retrace: {name} has shape {tuple(x.shape)}, expected {shape}")


def general_off_policy_returns_from_q_and_v(
    q_t: jnp.ndarray,
    v_t: jnp.ndarray,
    r_t: jnp.ndarray,
    discount_t: jnp.ndarray,
    c_t: jnp.ndarray,
) -> jnp.ndarray:
    """Off-policy returns ``G_t`` for times ``0 … K-1`` from one window of ``K`` transitions.

    Recursion (backwards from ``G_{K-1} = r_K + γ_K v_K``)::

        G_t = r_{t+1} + γ_{t+1} (v_{t+1} − c_{t+1} q_{t+1} + c_{t+1} G_{t+1})

    Args:
      q_t: f32[K-1] Q of the behaviour actions at times 1 … K-1.
      v_t: f32[K] state values under the target policy at times 1 … K.
      r_t: f32[K] rewards at times 1 … K.
      discount_t: f32[K] discounts at times 1 … K.
      c_t: f32[K-1] trace coefficients at times 1 … K-1.

    Returns:
      f32[K] the returns ``G_0 … G_{K-1}``.
    """
    if v_t.ndim != 1:
        raise ValueError(f"retrace: v_t must have rank 1 (one sequence), got shape {v_t.shape}")
    num_steps = v_t.shape[0]
    _check("r_t", r_t, (num_steps,))
    _check("discount_t", discount_t, (num_steps,))
    _check("q_t", q_t, (num_steps - 1,))
    _check("c_t", c_t, (num_steps - 1,))

    g_last = r_t[-1] + discount_t[-1] * v_t[-1]

    def body(g_next, xs):
        r, d, v, c, q = xs
        g = r + d * (v - c * q + c * g_next)
        return g, g

    _, g_head = jax.lax.scan(
        body,
        g_last,
        (r_t[:-1], discount_t[:-1], v_t[:-1], c_t, q_t),
        reverse=True,
        unroll=num_steps <= 32,  # short windows: unrolling halves XLA compile time on CPU
    )
    return jnp.concatenate([g_head, g_last[None]])


def retrace_continuous(
    q_tm1: jnp.ndarray,
    q_t: jnp.ndarray,
    v_t: jnp.ndarray,
    r_t: jnp.ndarray,
    discount_t: jnp.ndarray,
    log_rhos: jnp.ndarray,
    lambda_: jnp.ndarray | float,
    stop_target_gradients: bool = True,
) -> jnp.ndarray:
    """Retrace errors ``G_t − q_tm1[t]`` for one sequence of ``K`` transitions (Munos et al. 2016).

    Traces ``c_t = λ_t · min(1, exp(log_rhos_t))`` (computed as ``exp(min(log_rhos, 0))`` so an
    extreme ratio can never overflow). See the module docstring for the time ranges and for how
    terminations (``discount_t = 0``) and truncations (``lambda_`` vector 0 at the final
    observation) are encoded.

    Args:
      q_tm1: f32[K] Q-values being learnt, times 0 … K-1.
      q_t: f32[K-1] Q-values of the behaviour actions, times 1 … K-1.
      v_t: f32[K] target-policy values, times 1 … K.
      r_t: f32[K] rewards, times 1 … K.
      discount_t: f32[K] discounts, times 1 … K.
      log_rhos: f32[K-1] log importance ratios π/μ at the behaviour actions, times 1 … K-1.
      lambda_: scalar or f32[K-1] mixing parameter λ, times 1 … K-1.
      stop_target_gradients: stop gradients through the targets (the usual regression setup).

    Returns:
      f32[K] Retrace errors ``G_t − q_tm1[t]`` for times 0 … K-1.
    """
    if v_t.ndim != 1:
        raise ValueError(f"retrace: v_t must have rank 1 (one sequence), got shape {v_t.shape}")
    num_steps = v_t.shape[0]
    _check("q_tm1", q_tm1, (num_steps,))
    _check("log_rhos", log_rhos, (num_steps - 1,))
    lambda_ = jnp.asarray(lambda_, jnp.float32)
    if lambda_.ndim not in (0, 1) or (lambda_.ndim == 1 and lambda_.shape != log_rhos.shape):
        raise ValueError(
            f"retrace: lambda_ has shape {lambda_.shape}, expected () or {log_rhos.shape}"
        )
    c_t = lambda_ * jnp.exp(jnp.minimum(log_rhos, 0.0))
    target_tm1 = general_off_policy_returns_from_q_and_v(q_t, v_t, r_t, discount_t, c_t)
    if stop_target_gradients:
        target_tm1 = jax.lax.stop_gradient(target_tm1)
    return target_tm1 - q_tm1
