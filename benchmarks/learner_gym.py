"""The learner on standard locomotion (issue 16): gymnasium's HalfCheetah-v5 and Ant-v5.

``poem.learner`` is run through its population code path: ``--seeds`` independently
initialised agents (one per seed) in one :class:`~poem.learner.LearnerState`, each acting in its
own environment, one jitted ``act`` for all of them and one vmapped ``update`` per due update,
as ``poem train`` drives it. Terminations (Ant falls) are ``discount = 0``; the 1,000-step time
limit is a truncation (``discount = 1``, the target bootstraps). Every ``--eval-every``
environment steps per agent, each agent's policy mean plays ``--eval-episodes`` full episodes
(fixed seeds) and their mean return is recorded, with the updates done, updates/s and the wall
time so far.

Settings (``--settings``, comma-separated; each a set of LearnerConfig / HParams values):

  preset      the ``laptop`` preset's learner (poem 0.4: the recipe's at samples per insert
              8, entropy cost 1e-4), with reward scale 1 (the presets' 0.01 is sized for the
              sumo game's ±100)
  recipe      the from-scratch sumo arms' learner (``poem.experiment.RECIPE_LEARNER_0_9``: twin
              critics, 128×128, batch 32 × k = 10, 2 value samples, samples per insert 32,
              entropy cost 1e-4)
  recipe_tanh ``recipe`` with ``squash: tanh`` (SAC's squashed Gaussian) and entropy cost 1e-2
  issue16     the loop measured in issue 16: as ``preset`` with samples per insert 256 and
              entropy cost 1e-2
  twin        ``issue16`` with twin critics (clipped double-Q, ``num_critics = 2``)
  twin_small  ``twin`` with 128×128 networks and 2 value samples (a cheaper update)
  twin_small_r100k  ``twin_small`` with a replay of 100,000 sequences (1M transitions, SAC's;
              every other setting keeps 10,000, 100k transitions)
  laptop      the ``laptop`` preset's learner today (poem 0.10): ``recipe`` at batch 8 with
              SAC's squashed Gaussian and its learned entropy cost (initial 1e-3, target
              entropy −|A|: −8 on the sumo ant, −6 on HalfCheetah)
  laptop_b32  ``laptop`` at poem 0.7–0.9's batch 32 (the "laptop" rows of RESULTS.md before
              poem 0.10)

Every setting uses discount 0.99, the locomotion tasks' usual one (the sumo recipe's 0.995 is
sized to its time-out), and reward scale 1.

    python benchmarks/learner_gym.py --steps 100000 --json benchmarks/results/learner_gym.json
    python benchmarks/learner_gym.py --tasks Ant-v5 --settings twin --steps 300000
    python benchmarks/learner_gym.py --quick          # both tasks, a few thousand steps, < 60 s

The JSON file (``--json``) is rewritten after every evaluation, so a long run can be watched
and its curve survives an interruption. The last line of output is one JSON object with, per
``task/setting``, the last evaluation's mean return, its steps, updates/s and wall time.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from poem import learner
from poem.experiment import (
    RECIPE_ENTROPY_COST,
    RECIPE_LEARNER,
    RECIPE_LEARNER_0_9,
    RECIPE_POLICY,
    preset,
)
from poem.learner.networks import squash_action

ISSUE16_SIZES = {
    "actor_hidden": (256, 256),
    "critic_hidden": (256, 256),
    "batch_size": 64,
    "num_value_samples": 4,
    "num_critics": 1,
}
"""The learner sizes issue 16 measured with (256×256, batch 64 × k = 10, 4 value samples)."""
SETTINGS: dict[str, dict] = {
    "preset": {**RECIPE_LEARNER_0_9, "samples_per_insert": 8.0, "entropy_cost": 1e-4},
    "recipe": {**RECIPE_LEARNER_0_9, "entropy_cost": 1e-4},
    # the recipe's learner with SAC's squashed Gaussian (tanh of the sample, the executed
    # action's entropy) at entropy cost 1e-2 (with reward scale 1: ≈ SAC's α per reward)
    "recipe_tanh": {**RECIPE_LEARNER_0_9, "entropy_cost": 1e-2, "squash": "tanh"},
    "issue16": {"samples_per_insert": 256.0, "entropy_cost": 1e-2},
    "twin": {"samples_per_insert": 256.0, "entropy_cost": 1e-2, "num_critics": 2},
    "twin_small": {
        "samples_per_insert": 256.0,
        "entropy_cost": 1e-2,
        "num_critics": 2,
        "actor_hidden": (128, 128),
        "critic_hidden": (128, 128),
        "num_value_samples": 2,
    },
    "laptop": {
        **RECIPE_LEARNER,
        **RECIPE_POLICY,
        "target_entropy": "-|A|",
        "entropy_cost": RECIPE_ENTROPY_COST,
    },
}
# the laptop preset's learner of poem 0.7-0.9 (batches of 32 sequences; RESULTS.md's "laptop"
# rows before poem 0.10)
SETTINGS["laptop_b32"] = {**SETTINGS["laptop"], **RECIPE_LEARNER_0_9}
# twin_small with SAC's replay of 1M transitions (100,000 sequences of k = 10), not 10,000
SETTINGS["twin_small_r100k"] = {**SETTINGS["twin_small"], "replay_capacity": 100_000}
# twin_small at SAC's update count: batches of 26 sequences (260 transitions) at the same replay
# ratio make ≈1 update per environment step (SAC: 1 of 256), against twin_small's 0.4 of 640
SETTINGS["twin_small_b26"] = {**SETTINGS["twin_small"], "batch_size": 26}
# twin_small_b26 with SAC's one-step targets: sequences of one transition (k = 1, where Retrace
# is the one-step TD target), batches of 256 at the same replay ratio (one update per step) and
# the same 100k transitions of replay
SETTINGS["twin_small_k1"] = {
    **SETTINGS["twin_small_b26"],
    "sequence_length": 1,
    "batch_size": 256,
    "replay_capacity": 100_000,
}
HPARAM_FIELDS = {f for f in learner.HParams._fields}
TASKS = ("HalfCheetah-v5", "Ant-v5")


def learner_setup(
    setting: str, obs_dim: int, act_dim: int, num_agents: int
) -> tuple[learner.LearnerConfig, learner.HParams]:
    """The LearnerConfig and HParams of a named setting, for a task's observation/action sizes."""
    # the settings name their sizes (ISSUE16_SIZES unless they say otherwise), not the laptop
    # preset's learner, which changed in poem 0.4
    base = dataclasses.replace(preset("paper").learner, **ISSUE16_SIZES)
    values = dict(SETTINGS[setting])
    if values.get("target_entropy") == "-|A|":
        values["target_entropy"] = -float(act_dim)  # SAC's heuristic
    hp_values = {k: values.pop(k) for k in list(values) if k in HPARAM_FIELDS}
    fixed = {
        "reward_scale": 1.0,
        "actor_delay": 0,
        "anchor_weight": 0.0,
        "anchor_decay_updates": 0,
        "replay_capacity": 100_000 // base.sequence_length,  # unless the setting names its own
        "min_replay_size": 100,
    }
    config = dataclasses.replace(base, obs_dim=obs_dim, act_dim=act_dim, **{**fixed, **values})
    # the paper preset's hparams (discount 0.99, the locomotion tasks' usual one, and the
    # learning rates and Retrace λ every preset shares); each setting names its entropy cost
    hp_defaults = dataclasses.asdict(preset("paper").hparams)
    hp_defaults.update(hp_values)
    hp_defaults["target_update_period"] = int(hp_defaults["target_update_period"])
    return config, learner.default_hparams(num_agents, **hp_defaults)


def evaluate(task: str, state: learner.LearnerState, episodes: int, seed: int) -> list[float]:
    """Mean undiscounted return of each agent's policy mean over ``episodes`` fixed-seed episodes
    (all agents' episodes stepped together, one ``act`` call per step)."""
    import gymnasium as gym

    p = state.num_agents
    envs = [gym.make(task) for _ in range(p * episodes)]
    obs = np.stack([e.reset(seed=seed + i % episodes)[0] for i, e in enumerate(envs)])
    ids = np.repeat(np.arange(p), episodes)
    alive = np.ones(len(envs), bool)
    total = np.zeros(len(envs))
    key = jax.random.key(0)
    while alive.any():
        action, _ = learner.act(state, ids, obs.astype(np.float32), key, deterministic=True)
        action = np.asarray(action)
        for i in np.flatnonzero(alive):
            o, r, term, trunc, _ = envs[i].step(
                squash_action(state.config.squash, np.asarray(action[i]))
            )
            obs[i] = o
            total[i] += r
            alive[i] = not (term or trunc)
    return [float(total[ids == a].mean()) for a in range(p)]


def run(
    task: str,
    setting: str,
    steps: int,
    seeds: int,
    eval_every: int,
    eval_episodes: int,
    on_eval=None,
) -> dict:
    """Train ``seeds`` agents for ``steps`` environment steps each; returns the curve."""
    import gymnasium as gym

    envs = [gym.make(task) for _ in range(seeds)]
    obs_dim = envs[0].observation_space.shape[0]
    act_dim = envs[0].action_space.shape[0]
    config, hparams = learner_setup(setting, obs_dim, act_dim, seeds)
    key = jax.random.key(0)
    key, init_key = jax.random.split(key)
    state = learner.init(init_key, config, seeds, hparams)
    replay = learner.PopulationReplay(seeds, config)
    rng = np.random.default_rng(0)
    obs = np.stack([e.reset(seed=1000 + i)[0] for i, e in enumerate(envs)]).astype(np.float32)
    ids = np.arange(seeds)
    policy = learner.policy_params(state)
    curve: dict = {
        "task": task,
        "setting": setting,
        "seeds": seeds,
        "learner": config.to_dict(),
        "hparams": {k: np.asarray(v).tolist()[0] for k, v in hparams._asdict().items()},
        "steps": [],
        "returns": [],
        "updates": [],
        "updates_per_s": [],
        "wall_s": [],
    }
    # updates counts population update calls (each trains every due agent)
    num_updates, update_time = 0, 0.0
    t0 = time.perf_counter()
    for step in range(1, steps + 1):
        key, act_key = jax.random.split(key)
        action, log_prob = learner.act(policy, ids, obs, act_key)
        action, log_prob = np.asarray(action), np.asarray(log_prob)
        next_obs = np.empty_like(obs)
        reward = np.empty(seeds, np.float32)
        terminated = np.zeros(seeds, bool)
        truncated = np.zeros(seeds, bool)
        for i, env in enumerate(envs):
            o, r, terminated[i], truncated[i], _ = env.step(squash_action(config.squash, action[i]))
            next_obs[i], reward[i] = o, r
        last = terminated | truncated
        replay.add(
            ids, ids, obs, action, log_prob, reward, np.where(terminated, 0.0, 1.0), next_obs, last
        )
        state = learner.update_normalizer(state, ids, obs)
        tu = time.perf_counter()
        # one call trains every agent that is due; waiting until all ready agents are due
        # (or one owes two) keeps agents whose buffers filled at different times in step, so
        # that calls are not spent on one agent each
        while (due := replay.updates_due()).any() and (
            (due[replay.ready] > 0).all() or due.max() >= 2
        ):
            state, _ = learner.update(state, replay.sample(rng, agents=due > 0))
            num_updates += 1
        update_time += time.perf_counter() - tu
        policy = learner.policy_params(state)
        for i in np.flatnonzero(last):
            next_obs[i] = envs[i].reset()[0]
        obs = next_obs
        if step % eval_every == 0 or step == steps:
            returns = evaluate(task, state, eval_episodes, seed=10_000)
            wall = time.perf_counter() - t0
            curve["steps"].append(step)
            curve["returns"].append(returns)
            curve["updates"].append(num_updates)
            curve["updates_per_s"].append(round(num_updates / max(update_time, 1e-9), 2))
            curve["wall_s"].append(round(wall, 1))
            print(
                f"  {task} {setting}: {step:,} steps, return "
                f"{' / '.join(f'{r:,.0f}' for r in returns)}, {num_updates:,} updates "
                f"({curve['updates_per_s'][-1]:.1f}/s), {wall:,.0f} s",
                flush=True,
            )
            if on_eval is not None:
                on_eval(curve)
    return curve


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="both tasks, a few thousand steps")
    p.add_argument("--tasks", default=",".join(TASKS))
    p.add_argument("--settings", default="preset,twin")
    p.add_argument("--steps", type=int, default=100_000, help="environment steps per agent")
    p.add_argument("--seeds", type=int, default=2, help="agents (independent seeds)")
    p.add_argument("--eval-every", type=int, default=10_000)
    p.add_argument("--eval-episodes", type=int, default=5)
    p.add_argument("--json", type=Path, help="write the curves here (after every evaluation)")
    args = p.parse_args()
    if args.quick:
        args.steps, args.eval_every, args.eval_episodes = 1_200, 1_200, 1
        args.settings = "twin_small"
    for name in args.settings.split(","):
        if name not in SETTINGS:
            sys.exit(f"learner_gym: unknown setting {name!r}; settings: {', '.join(SETTINGS)}")
    results: dict = {
        "benchmark": "learner_gym",
        "args": {k: str(v) for k, v in vars(args).items()},
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "curves": [],
    }
    try:
        from env_throughput import machine_info  # this folder's shared machine description

        results["machine"] = machine_info()
    except ImportError:
        pass

    def save(_curve=None) -> None:
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            tmp = args.json.with_suffix(".tmp")
            tmp.write_text(json.dumps(results, indent=1))
            tmp.replace(args.json)

    summary = {}
    for task in args.tasks.split(","):
        for setting in args.settings.split(","):
            curve: dict = {}
            results["curves"].append(curve)

            def on_eval(c, slot=curve):
                slot.update(c)
                save()

            run(task, setting, args.steps, args.seeds, args.eval_every, args.eval_episodes, on_eval)
            summary[f"{task}/{setting}"] = {
                "steps": curve["steps"][-1],
                "mean_return": round(float(np.mean(curve["returns"][-1])), 1),
                "returns": [round(r, 1) for r in curve["returns"][-1]],
                "updates_per_s": curve["updates_per_s"][-1],
                "wall_s": curve["wall_s"][-1],
            }
    save()
    print(json.dumps({"benchmark": "learner_gym", **summary}))


if __name__ == "__main__":
    main()
