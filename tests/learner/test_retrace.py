"""Retrace (Munos et al. 2016) against hand-computed values and a brute-force eq. (3) reference."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from poem.learner.retrace import general_off_policy_returns_from_q_and_v, retrace_continuous


def test_hand_computed_two_steps():
    # K = 2, c = λ·min(1, e^0) = 1:
    #   G_1 = r_2 + γ_2 v_2 = 1 + 0.5·3 = 2.5
    #   G_0 = r_1 + γ_1 (v_1 − c_1 q_1 + c_1 G_1) = 1 + 0.5·(1 − 2 + 2.5) = 1.75
    err = retrace_continuous(
        q_tm1=jnp.array([0.25, 0.5]),
        q_t=jnp.array([2.0]),
        v_t=jnp.array([1.0, 3.0]),
        r_t=jnp.array([1.0, 1.0]),
        discount_t=jnp.array([0.5, 0.5]),
        log_rhos=jnp.array([0.0]),
        lambda_=1.0,
    )
    np.testing.assert_allclose(err, [1.75 - 0.25, 2.5 - 0.5], rtol=1e-6)


def test_traces_are_truncated_importance_weights():
    # log_rho = +3 is truncated to c = λ; log_rho = log(0.5) gives c = 0.5·λ.
    kw = dict(
        q_tm1=jnp.zeros(2),
        q_t=jnp.array([2.0]),
        v_t=jnp.array([1.0, 3.0]),
        r_t=jnp.zeros(2),
        discount_t=jnp.ones(2),
    )
    for log_rho, c in ((3.0, 0.8), (np.log(0.5), 0.4)):
        err = retrace_continuous(log_rhos=jnp.array([log_rho]), lambda_=0.8, **kw)
        # G_0 = v_1 − c q_1 + c G_1, G_1 = v_2 = 3
        np.testing.assert_allclose(err[0], 1.0 - 2.0 * c + 3.0 * c, rtol=1e-6)


_retrace_jit = jax.jit(retrace_continuous)  # one compilation for all seeds


def _random_episode_window(rng, num_steps):
    """Flags for a window of K transitions crossing several episode boundaries.

    ``final[t]``: o_t is the final observation of an episode (no action follows it);
    ``terminal[t]``: the transition t → t+1 terminated the episode (discount 0).
    """
    final = np.zeros(num_steps + 1, bool)
    terminal = np.zeros(num_steps, bool)
    for t in range(num_steps):
        if final[t]:
            continue  # a new episode starts at t+1
        if rng.random() < 0.25:
            final[t + 1] = True
            terminal[t] = rng.random() < 0.5  # else: truncation (time limit)
    return final, terminal


def _brute_force(q_tm1, q_t, v_t, r_t, discount_t, c, final):
    """Munos et al. 2016 eq. (3) written out as the nested sum, one start state at a time:

    G_s = Q(x_s, a_s) + Σ_{t=s}^{end} (Π_{i=s}^{t-1} γ_i)(Π_{j=s+1}^{t} c_j)
                                       [r_t + γ_t V(x_{t+1}) − Q(x_t, a_t)]
    where the sum stops at the window's end or after the transition into the episode's final
    observation. Arrays are indexed by the time of the transition's *start*: r_t[t], γ[t],
    V(x_{t+1}) = v_t[t]; Q(x_t, a_t) = q_tm1[s] at t = s and q_t[t-1] afterwards; c[t] for t ≥ 1.
    """
    num_steps = len(q_tm1)
    out = np.full(num_steps, np.nan)
    for s in range(num_steps):
        if final[s]:
            continue
        total = q_tm1[s]
        for t in range(s, num_steps):
            disc_prod = np.prod(discount_t[s:t]) if t > s else 1.0
            trace_prod = np.prod([c[j] for j in range(s + 1, t + 1)]) if t > s else 1.0
            q_here = q_tm1[s] if t == s else q_t[t - 1]
            total += disc_prod * trace_prod * (r_t[t] + discount_t[t] * v_t[t] - q_here)
            if final[t + 1]:
                break
        out[s] = total - q_tm1[s]
    return out


@pytest.mark.parametrize("seed", range(8))
def test_matches_brute_force_with_terminations_and_truncations(seed):
    rng = np.random.default_rng(seed)
    num_steps = 12
    final, terminal = _random_episode_window(rng, num_steps)
    gamma, lam = 0.9, 0.8
    q_tm1 = rng.normal(size=num_steps)
    q_t = rng.normal(size=num_steps - 1)
    v_t = rng.normal(size=num_steps)
    r_t = rng.normal(size=num_steps)
    discount_t = gamma * (~terminal).astype(float)
    log_rhos = rng.normal(size=num_steps - 1)
    # The sequence encoding used by the learner: the trace is cut at final observations via a
    # per-step λ (mask[t] = not final[t]); the discount stays γ on truncation.
    lambda_t = lam * (~final[1:num_steps]).astype(float)

    got = _retrace_jit(
        *(
            jnp.asarray(x, jnp.float32)
            for x in (q_tm1, q_t, v_t, r_t, discount_t, log_rhos, lambda_t)
        )
    )
    c = np.zeros(num_steps)
    c[1:] = lam * np.minimum(1.0, np.exp(log_rhos))
    want = _brute_force(q_tm1, q_t, v_t, r_t, discount_t, c, final)
    valid = ~final[:num_steps]
    assert valid.sum() >= num_steps // 2
    np.testing.assert_allclose(np.asarray(got)[valid], want[valid], rtol=1e-5, atol=1e-5)


def test_no_boundaries_scalar_lambda_matches_brute_force():
    rng = np.random.default_rng(42)
    num_steps = 10
    args = [rng.normal(size=n) for n in (num_steps, num_steps - 1, num_steps, num_steps)]
    discount_t = np.full(num_steps, 0.97)
    log_rhos = rng.normal(size=num_steps - 1)
    got = retrace_continuous(
        *(jnp.asarray(a, jnp.float32) for a in args),
        jnp.asarray(discount_t, jnp.float32),
        jnp.asarray(log_rhos, jnp.float32),
        1.0,
    )
    c = np.concatenate([[0.0], np.minimum(1.0, np.exp(log_rhos))])
    want = _brute_force(*args, discount_t, c, np.zeros(num_steps + 1, bool))
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)


def test_termination_cuts_everything_after_it():
    # Terminal transition at t = 1: the targets for t ≤ 1 must not depend on data after it.
    base = dict(
        q_tm1=jnp.zeros(4),
        q_t=jnp.ones(3),
        v_t=jnp.ones(4),
        r_t=jnp.ones(4),
        discount_t=jnp.array([0.9, 0.0, 0.9, 0.9]),
        log_rhos=jnp.zeros(3),
        lambda_=1.0,
    )
    a = retrace_continuous(**base)
    b = retrace_continuous(
        **{**base, "r_t": jnp.array([1.0, 1.0, 50.0, -7.0]), "v_t": jnp.array([1.0, 9.0, 3.0, 4.0])}
    )
    np.testing.assert_allclose(a[:2], b[:2])
    np.testing.assert_allclose(a[1], 1.0)  # G_1 = r only


def test_single_transition_window():
    err = retrace_continuous(
        jnp.array([0.5]),
        jnp.zeros((0,)),
        jnp.array([2.0]),
        jnp.array([1.0]),
        jnp.array([0.5]),
        jnp.zeros((0,)),
        0.9,
    )
    np.testing.assert_allclose(err, [1.0 + 0.5 * 2.0 - 0.5])


def test_vmap_over_batch_and_stop_gradient():
    rng = np.random.default_rng(0)
    batch, num_steps = 5, 6
    q_tm1 = jnp.asarray(rng.normal(size=(batch, num_steps)), jnp.float32)
    rest = [
        jnp.asarray(rng.normal(size=(batch, n)), jnp.float32)
        for n in (num_steps - 1, num_steps, num_steps)
    ]
    discount = jnp.full((batch, num_steps), 0.9)
    log_rhos = jnp.asarray(rng.normal(size=(batch, num_steps - 1)), jnp.float32)
    batched = jax.vmap(retrace_continuous, in_axes=(0, 0, 0, 0, 0, 0, None))(
        q_tm1, *rest, discount, log_rhos, 0.9
    )
    for i in range(batch):
        single = retrace_continuous(q_tm1[i], *(x[i] for x in rest), discount[i], log_rhos[i], 0.9)
        np.testing.assert_allclose(batched[i], single, rtol=1e-6)
    # d/dq_tm1 of Σ err = −1 everywhere (the target is a constant); q_t gets no gradient.
    grads = jax.grad(
        lambda q, qt: jnp.sum(
            retrace_continuous(q, qt, rest[1][0], rest[2][0], discount[0], log_rhos[0], 0.9)
        ),
        argnums=(0, 1),
    )(q_tm1[0], rest[0][0])
    np.testing.assert_allclose(grads[0], -np.ones(num_steps))
    np.testing.assert_allclose(grads[1], np.zeros(num_steps - 1))


def test_shape_errors_name_the_argument():
    with pytest.raises(ValueError, match="q_t"):
        general_off_policy_returns_from_q_and_v(
            jnp.zeros(3), jnp.zeros(3), jnp.zeros(3), jnp.zeros(3), jnp.zeros(2)
        )
    with pytest.raises(ValueError, match="lambda_"):
        retrace_continuous(
            jnp.zeros(3),
            jnp.zeros(2),
            jnp.zeros(3),
            jnp.zeros(3),
            jnp.zeros(3),
            jnp.zeros(2),
            jnp.zeros(3),
        )
    with pytest.raises(ValueError, match="q_tm1"):
        retrace_continuous(
            jnp.zeros(4), jnp.zeros(2), jnp.zeros(3), jnp.zeros(3), jnp.zeros(3), jnp.zeros(2), 1.0
        )
