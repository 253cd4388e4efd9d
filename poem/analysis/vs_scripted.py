"""Agents against the scripted opponents (standing, random, charger): win/draw/loss rates.

The learner's sanity check of the sumo game: an agent that has learned to push beats a
standing opponent and a random one. Each agent plays side a of ``n_matches`` matches against
every scripted kind, in its own body (``bodies``; the game's body, ``sumo.body``, by default;
the scripted opponents always play in the game's body), with fixed episode seeds
(:func:`poem.analysis.matches.episode_seeds`; the same seeds for every agent and kind, so
agents are compared on the same start poses) and the policy means by default.

    rates = vs_scripted(policy, [0, 1], config.sumo, n_matches=32, seed=0)
    rates[0]["standing"]["win"]   # agent 0's share of wins against the standing opponent

:func:`vs_clone` plays the agents of a teacher run (``poem train --teacher``) against their own
frozen clones, the actors as cloned from the scripted teacher: did reinforcement learning
improve on the clone?
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import jax
import numpy as np

from poem.analysis.matches import MatchSpec, episode_seeds, play_matches
from poem.analysis.runs import RunAgents
from poem.errors import UserError
from poem.genotype import Genotype
from poem.learner import svg0
from poem.runtime.executor import SerialExecutor, StartOptions
from poem.sim import rules
from poem.sim.arena import SumoConfig
from poem.sim.body import body_sizes
from poem.sim.scripted import SCRIPTED, kinds_for


def vs_scripted(
    policy: svg0.PolicyParams,
    agent_ids: Sequence[int],
    config: SumoConfig,
    *,
    kinds: Sequence[str] | None = None,
    n_matches: int = 32,
    seed: int = 0,
    bodies: Mapping[int, Genotype] | None = None,
    strength: float = 1.0,
    deterministic: bool = True,
    batch_size: int = 64,
    nthread: int = 0,
    progress: Callable[[int], None] | None = None,
) -> dict[int, dict[str, dict[str, Any]]]:
    """``{agent: {kind: {"win", "draw", "loss": shares, "n", "reasons": {reason: count},
    "reasons_by_result": {"win"/"draw"/"loss": {reason: count}}, "mean_length"}}}`` of every
    agent on side a against every scripted kind in ``kinds``
    (None: every kind that can drive the game's body, :func:`scripted_kinds`);
    ``progress(k)`` is called with the number of matches that just finished."""
    if n_matches < 1:
        raise UserError(f"vs_scripted: n_matches must be >= 1, got {n_matches}")
    ant = config.genotype()  # the game's body, in which the scripted opponents play
    kinds = scripted_kinds(config, kinds)
    bodies = dict(bodies or {})
    seeds = episode_seeds(seed, n_matches, stream=7)
    specs = [(int(a), SCRIPTED.index(k), int(s)) for a in agent_ids for k in kinds for s in seeds]
    n_slots = min(batch_size, len(specs))
    ex = SerialExecutor(n_slots, config, nthread=nthread)
    ex.deterministic = deterministic
    slot_spec = np.full(n_slots, -1)
    results: list[tuple[int, int, int] | None] = [None] * len(specs)
    nxt = 0

    def fill(slots: np.ndarray) -> None:
        nonlocal nxt
        slots = slots[: max(0, min(len(slots), len(specs) - nxt))]
        if not len(slots):
            return
        batch = specs[nxt : nxt + len(slots)]
        ex.start(
            slots,
            np.array([(a, -1) for a, _, _ in batch]),
            [(bodies.get(a, ant), ant) for a, _, _ in batch],
            np.array([s for _, _, s in batch]),
            StartOptions(
                scripted=np.array([k for _, k, _ in batch]), strength=np.full(len(slots), strength)
            ),
        )
        slot_spec[slots] = np.arange(nxt, nxt + len(slots))
        nxt += len(slots)

    fill(np.arange(n_slots))
    key = jax.random.key(seed)
    step = 0
    while ex.running().any():
        exp = ex.step(policy, jax.random.fold_in(key, step))
        step += 1
        for slot, res, why, length in zip(
            exp.finished_slots, exp.outcome, exp.reason, exp.length, strict=True
        ):
            results[slot_spec[slot]] = (int(res), int(why), int(length))
        if progress is not None and len(exp.finished_slots):
            progress(len(exp.finished_slots))
        fill(exp.finished_slots)
    out: dict[int, dict[str, dict[str, Any]]] = {}
    for (a, k, _), r in zip(specs, results, strict=True):
        assert r is not None
        entry = out.setdefault(a, {}).setdefault(
            SCRIPTED[k],
            {
                "win": 0,
                "draw": 0,
                "loss": 0,
                "n": 0,
                "reasons": {},
                "reasons_by_result": {"win": {}, "draw": {}, "loss": {}},
                "mean_length": 0.0,
            },
        )
        res, why, length = r
        name = "win" if res == rules.A_WINS else "loss" if res == rules.B_WINS else "draw"
        entry[name] += 1
        entry["n"] += 1
        entry["mean_length"] += length
        reason = rules.REASON_NAMES[why]
        entry["reasons"][reason] = entry["reasons"].get(reason, 0) + 1
        by = entry["reasons_by_result"][name]
        by[reason] = by.get(reason, 0) + 1
    for per_kind in out.values():
        for entry in per_kind.values():
            n = entry["n"]
            for name in ("win", "draw", "loss"):
                entry[name] = entry[name] / n
            entry["mean_length"] /= n
    return out


def scripted_kinds(config: SumoConfig, kinds: Sequence[str] | None = None) -> tuple[str, ...]:
    """``kinds``, checked against the scripted opponents that can drive the game's body
    (:func:`poem.sim.scripted.kinds_for`: the charger drives the ant only); None: all of those."""
    allowed = kinds_for(body_sizes(config.genotype(), config.physics.mirror)[0])
    if kinds is None:
        return allowed
    bad = [k for k in kinds if k not in SCRIPTED]
    if bad:
        raise UserError(f"vs_scripted: unknown scripted kinds {bad}; expected {SCRIPTED}")
    unfit = [k for k in kinds if k not in allowed]
    if unfit:
        raise UserError(
            f"scripted kinds {unfit} cannot drive the game's body {config.body!r} "
            f"(the charger's gait is the ant's); this body has {list(allowed)}"
        )
    return tuple(kinds)


def vs_clone(
    run: RunAgents,
    agent_ids: Sequence[int],
    *,
    n_matches: int = 32,
    seed: int = 0,
    deterministic: bool = True,
    batch_size: int = 64,
    progress: Callable[[int], None] | None = None,
) -> dict[int, dict[str, Any]]:
    """``{agent: {"win", "draw", "loss": shares, "n"}}`` of every agent against its own frozen
    clone (:meth:`RunAgents.with_clones`), both in the agent's body, from the agent's side. The
    agent plays side a of the first half of the ``n_matches`` seeds and side b of the rest,
    so that neither side of the arena favours it."""
    if n_matches < 1:
        raise UserError(f"vs_clone: n_matches must be >= 1, got {n_matches}")
    both = run.with_clones()
    n = len(run.population)
    seeds = episode_seeds(seed, n_matches, stream=8)
    specs: list[MatchSpec] = []
    agent_side_a: list[bool] = []
    for a in agent_ids:
        body = run.agent(int(a)).genotype
        for j, s in enumerate(seeds):
            first = j < (n_matches + 1) // 2
            pair = (int(a), n + int(a)) if first else (n + int(a), int(a))
            specs.append(MatchSpec(*pair, body, body, int(s)))
            agent_side_a.append(first)
    res = play_matches(
        both, specs, deterministic=deterministic, batch_size=batch_size, progress=progress
    )
    out: dict[int, dict[str, Any]] = {}
    for spec, side_a, code in zip(specs, agent_side_a, res.outcome, strict=True):
        a = spec.agent_a if side_a else spec.agent_b
        entry = out.setdefault(a, {"win": 0, "draw": 0, "loss": 0, "n": 0})
        won = rules.A_WINS if side_a else rules.B_WINS
        lost = rules.B_WINS if side_a else rules.A_WINS
        entry["win" if code == won else "loss" if code == lost else "draw"] += 1
        entry["n"] += 1
    for entry in out.values():
        for name in ("win", "draw", "loss"):
            entry[name] = entry[name] / entry["n"]
    return out
