"""Learning to push (issues 3 and 8): body-fixed agents trained against scripted opponents.

Every *arm* is one training setup (shaping terms, annealing, curriculum, opponents); it trains
``--seeds`` independently initialised body-fixed agents (one population, no evolution) for
``--steps`` environment steps each, and every ``--eval-every`` steps per agent evaluates each
agent against the standing, random and charger opponents (``poem.analysis.vs_scripted``:
``--eval-matches`` matches per kind, policy means, fixed seeds; with ``--eval-sample`` also
with sampled actions). Agents train against a
uniform mix of the three scripted opponents (``league.warmup.probability = 1``), except the
``clone_selfplay`` arm, where they play each other only.

Arms (each a set of ``--set``-style overrides on the base config below):

  baseline     the game's default shaping: approach (1 per metre closed)
  velocity     + RoboSumo's velocity-towards-the-opponent term (4 ≙ 0.1 per m/s)
  push         + pushing the opponent out (10 per metre it moves away from the centre)
  curriculum   start distance 1.0 → 2.0 m over the first half of the steps
  clone        warm start (the presets' recipe): the charger cloned into each actor, critic
               alone for 500 updates, actor anchored to its clone (β = 10), game shaping only,
               trained against the standing opponent; clone_mix: the three opponents;
               clone_selfplay: each other
  clone_no_anchor[_delay2000]  the same without the anchor (and: critic alone for 2000
               updates)
  potential    from random weights with twin critics, 128×128 networks, batch 32 × k = 10,
               replay ratio 32, mostly potential-based shaping (approach 20, push-out 100,
               velocity 40) annealed to 0 by half of the steps, a draw penalty of 100 (a draw
               costs as much as a loss), the curriculum, vs standing + random
  potential_g998  potential with discount 0.998 (the draw penalty visible from the start)
  dense        as potential with approach 200 and push-out 200 per metre and no velocity term
  dense_g998   dense with discount 0.998
  arena        a platform growing from 1.2 to 2.3 m half size, velocity 400, push-out 200
  arena_g998   arena with discount 0.998
  potential_rr  potential with 64x64 networks at replay ratio 128
  arena_explore  arena with a policy-scale floor of 0.15 and entropy cost 1e-3
  arena_tanh   arena with SAC's squashed Gaussian (learner.squash tanh), entropy cost 1e-3
  arena_tanh_floor  arena_tanh with the shaping annealed to a quarter of its weight, not to 0
  arena_tanh_auto  arena_tanh with SAC's learned entropy cost (learner.target_entropy -8)
  arena_tanh_auto_floor  both: the learned entropy cost and the shaping floor
  arena_tanh_auto_floor_rr64  arena_tanh_auto_floor with 64x64 networks at replay ratio 64
  arena_tanh_auto_floor_2x  arena_tanh_auto_floor at replay ratio 64 (128x128 networks)
  arena_tanh_auto_floor_fast  arena_tanh_auto_floor with the platform at full size by a quarter
               of the steps (half in the others)
  arena_tanh_auto_floor_steady  arena_tanh_auto_floor with a third of the actor's learning rate
  arena_tanh_auto_floor_early  arena_tanh_auto_floor_fast with the shaping at its floor by a
               quarter of the steps too
  arena_tanh_auto_floor_reach  arena_tanh_auto_floor with approach and velocity_toward paid
               only down to leg contact (sumo.rewards.reach 0.9 m)
  arena_tanh_auto_floor_reach_g995  arena_tanh_auto_floor_reach at discount 0.995 (the
               time-out's cost seen from mid-match)
  arena_tanh_auto_floor_reach_g998  arena_tanh_auto_floor_reach at discount 0.998
  arena_tanh_auto_floor_reach_g995_r100k  arena_tanh_auto_floor_reach_g995 with 10x the replay
               (100,000 sequences, the whole 1M-step run)
  arena_tanh_auto_floor_reach_g995_rr8  arena_tanh_auto_floor_reach_g995 at replay ratio 8 (a
               quarter of the updates per step)
  arena_tanh_auto_floor_reach_g995_charger  arena_tanh_auto_floor_reach_g995 trained against
               all three scripted opponents (the charger too); _charger2: half of the
               matches against the charger; _charger_push: push-out never annealed
  arena_tanh_auto_floor_reach_g995_charger_league  that with a quarter of the matches between
               the arm's two learning agents; _charger_b8: batches of 8
               sequences at the same replay ratio (4x the updates per step; the laptop
               preset's learner since poem 0.10); _charger_b4: batches of 4 (8x);
               _charger_b8_h16: _b8 at a target entropy of -16 nats (SAC's -8);
               _charger_b8_standing2: _b8 with half of the matches against the standing ant;
               _charger_b8_k1: _b8 with one-step targets (sequences of one transition, 80 per
               batch)
  arena_tanh_win  arena_tanh with win 1000 and a draw costing 1000 (the game outweighs the
               shaping, as in RoboSumo)

The arms with a contact or upright term (contact, upright, all, strong, x100_standing,
selfplay, clone_no_anchor_recipe[_mix], scratch) are in RESULTS.md; they need poem <= 0.5.
So are the arms of the levers poem 0.9 removed, measured without a benefit: _cql (the
conservative critic), _sym (the symmetry-augmented replay), _reach_ar9 and _reach_g995_ar9
(correlated exploration noise), _charger_time (the time cost) and _charger_avg (the
Polyak-averaged actor); they need poem <= 0.8. _charger_past (a quarter of the matches against
frozen past snapshots, league.past, which poem 0.11 removed) needs poem <= 0.10.

    python benchmarks/learn_to_push.py                       # all arms, 2 seeds, 2M steps
    python benchmarks/learn_to_push.py --arms baseline,push --steps 1000000
    python benchmarks/learn_to_push.py --merge a.json b.json # one JSON + PNG from several runs
    python benchmarks/learn_to_push.py --keep DIR --json J   # checkpointed: if killed, the same
    python benchmarks/learn_to_push.py --keep DIR --json J --resume   # command + --resume goes on
    python benchmarks/learn_to_push.py --quick               # within 60 s
    python benchmarks/learn_to_push.py --diagnose DIR/arena --agent 0   # what it does
    python benchmarks/learn_to_push.py --diagnose charger    # what the scripted charger does
    python benchmarks/learn_to_push.py --diagnose DIR/arena --opponent random  # vs the random ant
    python benchmarks/learn_to_push.py --table a.json b.json # RESULTS.md's per-arm summary
    python benchmarks/learn_to_push.py --table a.json --curves  # and each arm's evaluations
    python benchmarks/learn_to_push.py --table a.json --windows 700k-1M,1.55M-2M  # other windows

Writes ``--json`` (curves) and a PNG next to it; the last line of output is one JSON object
with each arm's final rates and the steps at which it first won ≥ 90% against the standing
opponent.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from poem import configtools
from poem.analysis.vs_scripted import vs_scripted
from poem.experiment import (
    RECIPE_LEARNER_0_9,
    RECIPE_POLICY,
    ExperimentConfig,
    HParamsConfig,
    preset,
)
from poem.learner import svg0
from poem.learner.config import LearnerConfig
from poem.pbt.curriculum import CurriculumConfig
from poem.sim.arena import RewardConfig
from poem.sim.scripted import SCRIPTED
from poem.train.loop import Trainer

ARMS: dict[str, dict[str, Any]] = {
    "baseline": {},
    "velocity": {"sumo.rewards.velocity_toward": 4.0},
    "push": {"sumo.rewards.push_out": 10.0},
    "curriculum": {
        "league.curriculum.mode": "frames",
        "league.curriculum.start_distance": [1.0, 2.0],
    },
}
# contact, upright, all, strong, x100_standing, selfplay, clone_no_anchor_recipe[_mix], scratch:
# measured in RESULTS.md with a contact or upright term, they need poem <= 0.5
# warm start (the presets' recipe): behaviour cloning of the charger (poem.pbt.warmstart), the
# critic learning alone for 500 updates, then the actor anchored to its cloned self (β = 10)
CLONE = {
    "league.warm_start.teacher": "charger",
    "learner.actor_delay": 500,
    "learner.anchor_weight": 10.0,
    "hparams.entropy_cost": 1e-4,
}
NO_ANCHOR = {**CLONE, "learner.anchor_weight": 0.0}
STANDING = {"league.warmup.kinds": ["standing"]}
ARMS["clone"] = {**CLONE, **STANDING}
ARMS["clone_mix"] = dict(CLONE)
ARMS["clone_selfplay"] = {**CLONE, "league.warmup.probability": 0.0}
ARMS["clone_no_anchor"] = {**NO_ANCHOR, **STANDING}
ARMS["clone_no_anchor_delay2000"] = {**NO_ANCHOR, **STANDING, "learner.actor_delay": 2000}
# from random weights with the round-2 levers (issue 16): twin critics (clipped double-Q),
# 128×128 networks, batch 32 × k = 10 and 2 value samples (≈ 4× the agent-updates/s of the
# laptop learner) at replay ratio 32 (8× the updates per environment step), a draw costing as
# much as a loss (constant), the start-distance curriculum, trained against the standing and
# the random opponent
SCRATCH_LEARNER = {
    f"learner.{k}": list(v) if isinstance(v, tuple) else v for k, v in RECIPE_LEARNER_0_9.items()
}  # the laptop preset's learner of poem 0.7-0.9 (batch 32; 0.10's is the _charger_b8 arm's)
# "scratch" (the x100 shaping with a contact term) hugged: its contact and velocity terms paid
# ≈1,000 per match against ±100 for the game (83% draws at 300k steps).
# "potential": mostly potential-based shaping (approach 20 per metre closed, push-out 100 per
# metre the opponent is moved from the centre: both sum to net displacements), velocity
# towards the opponent ×10 RoboSumo's (≈ the game's size per match), no contact term, all
# annealed to 0 by half of the budget; the draw penalty (100) stays (poem 0.6's laptop recipe)
POTENTIAL_SHAPING = {"approach": 20.0, "velocity_toward": 40.0, "push_out": 100.0}
ARMS["potential"] = {
    **SCRATCH_LEARNER,
    **{f"sumo.rewards.{k}": v for k, v in POTENTIAL_SHAPING.items()},
    "sumo.rewards.draw": 100.0,
    "anneal": 0.5,
    "league.curriculum.mode": "frames",
    "league.curriculum.start_distance": [1.0, 2.0],
    "league.warmup.kinds": ["standing", "random"],
}
# the game's end seen from the start: at γ = 0.99 a draw penalty at step 500 is worth
# 0.99^500 · 100 ≈ 0.7 at the first step, so standing still costs almost nothing there while a
# fall costs 100; at γ = 0.998 (a horizon of the match's length) it is worth ≈ 37
ARMS["potential_g998"] = {**ARMS["potential"], "hparams.discount": 0.998}
# "dense": strong potential-based shaping only, so that walking at the opponent and moving it
# out pay as much as the velocity term did in "scratch" (which learned to walk within 60k
# steps) but cannot be farmed by hugging or pacing: approach 200 per metre closed (≈ 300 for
# the 1.5 m to contact), push-out 200 per metre the opponent moves from the centre (≈ 220 to
# the edge), no velocity or contact term, annealed to 0 by half of the steps; draw penalty 100
DENSE = {
    "sumo.rewards.approach": 200.0,
    "sumo.rewards.push_out": 200.0,
    "sumo.rewards.velocity_toward": 0.0,
}
ARMS["dense"] = {**ARMS["potential"], **DENSE}
ARMS["dense_g998"] = {**ARMS["dense"], "hparams.discount": 0.998}
# "arena": Bansal et al.'s growing arena. The platform's half size grows from 1.2 m (a torso
# out 1.0 m from the centre; at the 1.0 m start distance a 0.5 m push wins) to the game's
# 2.3 m by half of the steps, with the start distance 1 -> 2 m, so that wins against a standing
# opponent happen early and the game's +-100 is seen; the velocity term that taught "scratch"
# to walk (400, RoboSumo's x100), push-out 200, approach 20, no contact term, all annealed to
# 0 by half of the steps; draw penalty 100
ARMS["arena"] = {
    **ARMS["potential"],
    "sumo.rewards.velocity_toward": 400.0,
    "sumo.rewards.push_out": 200.0,
    "league.curriculum.platform_half_size": [1.2, 2.3],
}
ARMS["arena_g998"] = {**ARMS["arena"], "hparams.discount": 0.998}
# "arena_explore": every round-2 arm's policy scale sat at its floor (0.05) from ≈60k steps on,
# while the agents stood at leg contact (--diagnose); a floor of 0.15 and 10x the entropy cost
# "arena_tanh": the mean actions of every round-2 agent were bang-bang (50-70% beyond +-0.99):
# the clip learner's tanh mean saturates and its gradient vanishes. SAC's squashed Gaussian
# (learner.squash tanh) with the executed action's entropy at 1e-3 (≈ SAC's α per reward)
ARMS["arena_tanh"] = {**ARMS["arena"], "learner.squash": "tanh", "hparams.entropy_cost": 1e-3}
ARMS["arena_explore"] = {**ARMS["arena"], "hparams.entropy_cost": 1e-3, "learner.min_scale": 0.15}
# "arena_tanh" pushed the standing opponent out at 400k steps (0.28) and stopped once the
# shaping had annealed to 0 (500k). "arena_tanh_floor": every annealed term ends at a quarter
# of its weight instead of 0 (velocity 100, push-out 50 per metre from 500k steps on);
# "arena_tanh_win": the game outweighs the shaping, as in RoboSumo (win +2000, draw -1000
# against about 25 of velocity reward per match): win 1000 and a draw costing as much as a loss
FLOOR = {
    f"sumo.rewards.schedules.{t}.end": 0.25 for t in ("approach", "velocity_toward", "push_out")
}
ARMS["arena_tanh_floor"] = {**ARMS["arena_tanh"], **FLOOR}
# "arena_tanh_auto": in arena_tanh the policy scale grew (0.53 -> 0.66) as the shaping annealed:
# a fixed entropy cost outweighs rewards that shrink. SAC's learned temperature holds the
# entropy at a target instead (-8 nats, SAC's -|A|), starting from alpha 1e-3
ARMS["arena_tanh_auto"] = {**ARMS["arena_tanh"], "learner.target_entropy": -8.0}
# "arena_tanh_auto_floor": both fixes at once, the learned entropy cost and the shaping floor
ARMS["arena_tanh_auto_floor"] = {**ARMS["arena_tanh_auto"], **FLOOR}
ARMS["arena_tanh_win"] = {
    **ARMS["arena_tanh"],
    "sumo.rewards.win": 1000.0,
    "sumo.rewards.draw": 1000.0,
}
# "potential_rr": the potential arm's rewards (Ant-v5's ratio of velocity reward to the cost
# of a fall) with 4x the updates per environment step at about the same cost: 64x64
# networks at replay ratio 128 (0.4 updates per step of an agent; SAC does 1 at batch 256)
ARMS["potential_rr"] = {
    **ARMS["potential"],
    "learner.actor_hidden": [64, 64],
    "learner.critic_hidden": [64, 64],
    "learner.samples_per_insert": 128.0,
}
# "arena_tanh_auto_floor_rr64": the best arm's rewards and entropy with cheaper, more updates:
# pushing first appeared at ≈40k updates per agent (≈400k steps at replay ratio 32); 64x64
# networks do ≈2.2x the agent-updates/s of 128x128 ones, so replay ratio 64 gives 2x the
# updates per step at about the same wall time
ARMS["arena_tanh_auto_floor_rr64"] = {
    **ARMS["arena_tanh_auto_floor"],
    "learner.actor_hidden": [64, 64],
    "learner.critic_hidden": [64, 64],
    "learner.samples_per_insert": 64.0,
}
# "arena_tanh_auto_floor_2x": the same question without the smaller networks: the best arm's
# 128x128 networks at replay ratio 64 (2x the updates per step, ~2x the wall time per step)
ARMS["arena_tanh_auto_floor_2x"] = {
    **ARMS["arena_tanh_auto_floor"],
    "learner.samples_per_insert": 64.0,
}
# "arena_tanh_auto_floor_fast": pushing on the full platform began at 400k steps, as the
# training platform neared its full size (500k): the platform grows to full size by a quarter
# of the steps instead of half, the annealing unchanged (to its floor by half)
ARMS["arena_tanh_auto_floor_fast"] = {
    **ARMS["arena_tanh_auto_floor"],
    "curriculum": 0.25,
}
# "arena_tanh_auto_floor_early": in _fast the pushing still began after the shaping had reached
# its floor (500k steps), not when the platform had reached its size (250k): both by 250k
ARMS["arena_tanh_auto_floor_early"] = {**ARMS["arena_tanh_auto_floor_fast"], "anneal": 0.25}
# "arena_tanh_auto_floor_steady": the 2x arm's agent that pushed stopped within ≈1.2k updates
# (a re-evaluated checkpoint reproduced it): a third of the actor's learning rate (1e-4; the
# temperature's too, which shares it) for smaller steps of the policy per update
ARMS["arena_tanh_auto_floor_steady"] = {
    **ARMS["arena_tanh_auto_floor"],
    "hparams.actor_lr": 1e-4,
}
# "arena_tanh_auto_floor_crr": in both teacher runs the actors left a winning clone as soon as
# the anchor let go, and from random weights agents that pushed stopped within a few
# evaluations: SVG(0)'s only signal is the critic's action gradient. CRR's binary filter
# (learner.behaviour_weight 1) adds a pull of the policy mean towards the replayed actions whose
# advantage under the target networks is positive
ARMS["arena_tanh_auto_floor_crr"] = {
    **ARMS["arena_tanh_auto_floor"],
    "learner.behaviour_weight": 1.0,
}
# "arena_tanh_auto_floor_q4": with CRR's term the teacher run's critic rated 87-93% of the
# replayed actions below the policy's own while the league's return fell: a critic that
# over-values the policy's actions. Four critic heads instead of two, the minimum of all four
# in the targets and the actor's loss (more pessimistic than clipped double-Q)
ARMS["arena_tanh_auto_floor_q4"] = {**ARMS["arena_tanh_auto_floor"], "learner.num_critics": 4}
# "arena_tanh_auto_floor_reach": the pushing agents closed in to 0.4-0.7 m and pressed torso
# on torso without moving the opponent, while the charger walks it off from leg contact
# (≈0.9 m torso to torso). Approach and velocity_toward pay for closing in down to contact; the
# reach (sumo.rewards.reach 0.9) stops both at leg contact, so that only push-out pays within it
ARMS["arena_tanh_auto_floor_reach"] = {
    **ARMS["arena_tanh_auto_floor"],
    "sumo.rewards.reach": 0.9,
}
# "arena_tanh_auto_floor_reach_g995": the reach arm's agents pushed the opponent 0.3-0.6 m and
# then stalled under load until the time-out (--diagnose). At γ = 0.99 the time-out's -100 at
# step 500 is worth 100 · 0.99^340 ≈ 3 at step 160, where they stall; at γ = 0.995 it is ≈ 18
ARMS["arena_tanh_auto_floor_reach_g995"] = {
    **ARMS["arena_tanh_auto_floor_reach"],
    "hparams.discount": 0.995,
}
# "arena_tanh_auto_floor_reach_g995_r100k": in every arm, agents that pushed often stopped within
# an evaluation or two (g995's second root seed: 0.55 at 450k, 0.15-0.05 from 550k on). The
# replay keeps 10,000 sequences, ≈100k steps: the last tenth of a 1M-step run, so a skill the
# policy drifts away from soon leaves the critic's data too. 100,000 sequences keep the whole run
# (SAC's 1M transitions; 650 MiB per agent)
ARMS["arena_tanh_auto_floor_reach_g995_r100k"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995"],
    "learner.replay_capacity": 100_000,
}
# "arena_tanh_auto_floor_reach_g998": the horizon helped most of any lever (0.14 -> 0.40 against
# the standing opponent over 700k-1M at 0.99 -> 0.995); at 0.998 the time-out's -100 at step 500
# is worth ≈ 50 at step 160
ARMS["arena_tanh_auto_floor_reach_g998"] = {
    **ARMS["arena_tanh_auto_floor_reach"],
    "hparams.discount": 0.998,
}
# "arena_tanh_auto_floor_reach_g995_rr8": the onset of pushing came at 200-400k steps whatever
# the updates per step (_2x at ratio 64, _rr64): if the data rather than the updates bound it, a
# quarter of the updates per step (ratio 8, ≈2.8x the frames/s in the league) learns as much per
# step and 2.8x as much per CPU-second; the laptop preset's ratio
ARMS["arena_tanh_auto_floor_reach_g995_rr8"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995"],
    "learner.samples_per_insert": 8.0,
}
# "arena_tanh_auto_floor_reach_g995_charger": the g995 agents' matches not won end at leg contact,
# 1.1-1.3 m torso to torso, the agent still (0.1-0.3 m/s over the match against 0.7-1.8 in its
# wins, which charge the opponent off): against a motors-off opponent, pressing without moving
# it earns nothing. The charger presses back: a third of the training matches against it give
# the experience of contact under load, and it is the stretch goal's opponent
ARMS["arena_tanh_auto_floor_reach_g995_charger"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995"],
    "league.warmup.kinds": list(SCRIPTED),
}
# "arena_tanh_auto_floor_reach_g995_charger2": the charger lifted the standing opponent's wins
# from 0.38 to 0.48 over 700k-1M and the charger's own from 0.24 to 0.77; the draws left are
# still stalls at leg contact. Half of the training matches against the charger (the kinds are
# drawn uniformly, so a repeated kind weighs double), a quarter each against the other two
ARMS["arena_tanh_auto_floor_reach_g995_charger2"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995"],
    "league.warmup.kinds": ["standing", "random", "charger", "charger"],
}
# "arena_tanh_auto_floor_reach_g995_charger_push": with the charger, the draws left are still
# stalls with the opponent at 1.2-2.0 m from the centre, where push-out pays 50 per metre (a
# quarter of 200 from half of the budget on) against the game's 200 between a draw and a win.
# Push-out at its full weight throughout (the approach and velocity terms still anneal): every
# metre the opponent is moved out pays 200, a potential difference that only a net
# displacement earns
ARMS["arena_tanh_auto_floor_reach_g995_charger_push"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995_charger"],
    "sumo.rewards.schedules.push_out.kind": "constant",
}
# "arena_tanh_auto_floor_reach_g995_charger_b8": HalfCheetah learned more per step from
# SAC's update count (learner_gym twin_small_b26: batches of 26 sequences at the same replay
# ratio, ≈1 update per step, 57% of SAC's return at 100k steps against 48%). The charger arm
# makes 0.1 updates per step (batches of 32 sequences at ratio 32); batches of 8 at the same
# ratio make 0.4, each sample still replayed 32 times (the _2x arm raised the ratio instead)
ARMS["arena_tanh_auto_floor_reach_g995_charger_b8"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995_charger"],
    "learner.batch_size": 8,
}
# "arena_tanh_auto_floor_reach_g995_charger_b4": _b8 learned more per step than the charger arm
# (though less per update) from batches a quarter the size. Halving the batch again (0.8
# updates per step, each sample still replayed 32 times) asks whether the count of updates per
# step is still what limits: the laptop loop's agent-updates/s grow almost as the batch shrinks
# (train_throughput --quick: 120 at batch 32, 446 at 8)
ARMS["arena_tanh_auto_floor_reach_g995_charger_b4"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995_charger"],
    "learner.batch_size": 4,
}
# "arena_tanh_auto_floor_reach_g995_charger_b8_h16": _b8's sampled policy beat the standing ant
# 0.81 over 700k-1M where its mean won 0.63, and the draws left are stalls at contact: the
# behaviour policy is wide (scale 0.50-0.55 per dimension before the tanh, at SAC's target of
# -8 nats) and its noise breaks the stall that the mean holds. Half the target entropy (-16
# nats) narrows the behaviour towards the mean that is evaluated
ARMS["arena_tanh_auto_floor_reach_g995_charger_b8_h16"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995_charger_b8"],
    "learner.target_entropy": -16.0,
}
# "arena_tanh_auto_floor_reach_g995_charger_b8_standing2": _b8_h16 (a narrower behaviour) won
# no more against the standing ant (0.53 over 700k-1M, _b8 0.58), and its sampled policy won
# less (0.60 against 0.79): the stall at contact is the policy's, not its noise's. It is the one
# opponent the agents still draw against (0.40 of their evaluations over 700k-1M, against
# 0.00-0.04 against the other two). Half of the training matches against it (the kinds are drawn
# uniformly, so a repeated kind weighs double), a quarter each against the other two
ARMS["arena_tanh_auto_floor_reach_g995_charger_b8_standing2"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995_charger_b8"],
    "league.warmup.kinds": ["standing", "standing", "random", "charger"],
}
# "arena_tanh_auto_floor_reach_g995_charger_b8_k1": on HalfCheetah one-step targets learned more
# per step than Retrace over k = 10 at the same update count and transitions per update
# (learner_gym twin_small_k1 against twin_small_b26: 4,477 against 3,447 at 100k steps): a
# batch of 8 sequences holds only 8 independent windows of 10 consecutive transitions. _b8 with
# sequences of one transition (one-step targets), 80 per batch (the same 80 transitions per
# update and updates per step) and the same 100k transitions of replay
ARMS["arena_tanh_auto_floor_reach_g995_charger_b8_k1"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995_charger_b8"],
    "learner.sequence_length": 1,
    "learner.batch_size": 80,
    "learner.replay_capacity": 100_000,
}
# "arena_tanh_auto_floor_reach_g995_charger_league": the stall is a state the policy falls back
# to against an opponent that does not push back, while it beats the two that move. Bansal et
# al. train against a learning opponent: a quarter of the matches (league.warmup.probability
# 0.75) between the arm's two learning agents, the rest against the three scripted ones
ARMS["arena_tanh_auto_floor_reach_g995_charger_league"] = {
    **ARMS["arena_tanh_auto_floor_reach_g995_charger"],
    "league.warmup.probability": 0.75,
}
TERMS_ANNEALED = ("approach", "velocity_toward", "push_out")
LEARNER_DEFAULTS = {f.name: f.default for f in dataclasses.fields(LearnerConfig)}


def arm_config(
    arm: str,
    seeds: int,
    steps: int,
    n_matches: int,
    extra: dict[str, Any] | None = None,
    checkpoint_every: int | None = None,
) -> ExperimentConfig:
    """The base config (``laptop`` learner, body-fixed agents, scripted opponents, no
    evolution) with the arm's overrides; with ``checkpoint_every`` (steps per agent) the run
    checkpoints its whole state, replay included, that often, so that it can be resumed."""
    # the laptop preset's learner of poem 0.6-0.9 from scratch (no warm start, no anchor, no
    # critic-only phase) with the plain game's shaping (approach only) and the presets' entropy
    # cost: the arms below add their levers to this, whatever the preset's recipe is today
    base = configtools.to_dict(preset("laptop"))
    for key, value in SCRATCH_LEARNER.items():  # batch 32: the preset's is 8 since poem 0.10
        base["learner"][key.removeprefix("learner.")] = value
    base["sumo"]["rewards"] = configtools.to_dict(RewardConfig())
    # and the learner's own defaults where the laptop preset carries the arena recipe (poem
    # 0.7), so that every arm resolves as it did when it was measured
    base["hparams"] = configtools.to_dict(HParamsConfig(entropy_cost=1e-4))
    for key in RECIPE_POLICY:
        base["learner"][key] = LEARNER_DEFAULTS[key]
    # and poem 0.6's laptop budget where it shaped the base (ratio 8 for the arms that do not
    # set their own, no in-training scripted evaluation, its evolution clock)
    base["learner"]["samples_per_insert"] = 8.0
    base["run"]["scripted_eval_every_frames"] = 0
    base["league"]["evolution_interval_frames"] = 40_000
    base["league"]["evolution"]["eligibility_frames"] = 15_625
    base["league"]["evolution"]["recipient_cooldown_frames"] = 625
    base["league"]["curriculum"] = configtools.to_dict(CurriculumConfig())
    base["league"]["warm_start"]["teacher"] = "off"
    base["learner"]["actor_delay"] = 0
    base["learner"]["anchor_weight"] = 0.0
    base["learner"]["anchor_decay_updates"] = 0
    overrides: dict[str, Any] = {
        "league.n_body_fixed": seeds,
        "league.n_body_improving": 0,
        "league.n_matches": n_matches,
        "league.total_frames": steps * seeds,
        "league.evolution.warmup_frames": 10 * steps * seeds,  # no evolution event
        "league.warmup.probability": 1.0,
        "league.warmup.kinds": list(SCRIPTED),
        "run.checkpoint_every_frames": (checkpoint_every or 10 * steps) * seeds,
        "run.save_replay": checkpoint_every is not None,
        "run.keep_checkpoints": 2,
        "run.progress_seconds": 30.0,
        "run.log_every_frames": max(1, steps * seeds // 50),
    }
    spec = dict(ARMS[arm])
    anneal = spec.pop("anneal", False)  # True: to 0 at the end; a fraction: by that share
    overrides["league.curriculum.frames_to_final"] = max(
        1, int(steps * spec.pop("curriculum", 0.5))
    )
    if anneal:
        for t in TERMS_ANNEALED:
            overrides[f"sumo.rewards.schedules.{t}.kind"] = "linear"
            overrides[f"sumo.rewards.schedules.{t}.end_frames"] = max(
                1, int(steps * (1.0 if anneal is True else anneal))
            )
    overrides.update(spec)
    overrides.update(extra or {})
    for key, value in overrides.items():
        node = base
        *parents, leaf = key.split(".")
        for p in parents:
            node = node[p]
        if leaf not in node:
            raise KeyError(f"arm {arm}: unknown config key {key}")
        node[leaf] = value
    return configtools.from_dict(ExperimentConfig, base)


def _comparable(cfg: ExperimentConfig) -> dict[str, Any]:
    """The config as a dict, without ``sumo.physics.mirror``: every agent here is body-fixed,
    and the body-fixed ant is the same body under both mirror modes (tests/sim/test_body.py), so
    arms started by poem 0.2 (which load as ``mirror: edge``) can be resumed."""
    d = configtools.to_dict(cfg)
    d["sumo"]["physics"].pop("mirror", None)
    return d


def run_arm(
    arm: str,
    args: argparse.Namespace,
    save: Callable[[dict[str, Any]], None] | None = None,
    previous: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train one arm; ``save(partial)`` is called after every evaluation. With ``--keep`` the
    arm's run checkpoints at every evaluation; with ``--resume`` it continues from its last
    checkpoint, and ``previous`` (the arm's partial result) gives the curve up to there."""
    cfg = arm_config(
        arm,
        args.seeds,
        args.steps,
        args.matches,
        args.extra,
        checkpoint_every=args.eval_every if args.keep else None,
    )
    curve: list[dict[str, Any]] = []
    resumed: list[int] = []
    t_start = time.time()

    def evaluate(trainer: Trainer) -> None:
        t0 = time.time()
        policy = svg0.policy_params(trainer.learner)

        def rates_of(deterministic: bool) -> dict[int, dict[str, dict[str, Any]]]:
            return vs_scripted(
                policy,
                range(args.seeds),
                cfg.sumo,
                n_matches=args.eval_matches,
                seed=1234,
                deterministic=deterministic,
            )

        rates = rates_of(True)
        steps_done = trainer.counters.total_frames // args.seeds
        point = {
            "steps": int(steps_done),
            "wall": round(time.time() - t_start, 1),
            "eval_seconds": round(time.time() - t0, 1),
            "agents": {str(a): r for a, r in rates.items()},
        }
        if args.eval_sample:
            point["sampled"] = {str(a): r for a, r in rates_of(False).items()}
            point["eval_seconds"] = round(time.time() - t0, 1)
        curve.append(point)
        if save is not None:
            save(
                {
                    "arm": arm + args.label,
                    "curve": curve,
                    "partial": True,
                    **({"resumed_at": resumed} if resumed else {}),
                    "overrides": {**ARMS[arm], **args.extra},
                    "frames_per_second": 0.0,
                }
            )
        mean = {k: float(np.mean([rates[a][k]["win"] for a in rates])) for k in SCRIPTED}
        if args.eval_sample:
            by_agent = point["sampled"]
            sampled_standing = float(np.mean([r["standing"]["win"] for r in by_agent.values()]))
        print(
            f"[{arm}] {steps_done:>9,} steps  win standing {mean['standing']:.2f}  "
            f"random {mean['random']:.2f}  charger {mean['charger']:.2f}  "
            + (f"(sampled: standing {sampled_standing:.2f})  " if args.eval_sample else "")
            + f"({time.time() - t_start:.0f} s)",
            file=sys.stderr,
            flush=True,
        )

    with tempfile.TemporaryDirectory() as tmp:
        where = Path(args.keep) if args.keep else Path(tmp)
        run_path = where / (arm + args.label)
        if args.resume and run_path.exists():
            trainer = Trainer.resume(run_path, quiet=args.quiet)
            if _comparable(trainer.config) != _comparable(cfg):
                trainer.close()
                raise SystemExit(
                    f"--resume: {run_path} was made with other settings than "
                    "this command's (--steps, --seeds, --set, ...); give the same"
                )
            done = trainer.counters.total_frames // args.seeds
            # points evaluated after the checkpoint are evaluated again
            curve.extend(p for p in (previous or {}).get("curve", []) if p["steps"] <= done)
            # a resumed run continues with fresh matches (those in play at the checkpoint are
            # not saved): statistically the same run, not bit-identical to an unbroken one
            resumed.extend([*(previous or {}).get("resumed_at", []), done])
            t_start -= curve[-1]["wall"] if curve else 0.0
            print(f"[{arm}] resumed at {done:,} steps from {run_path}", file=sys.stderr, flush=True)
            if not curve:
                evaluate(trainer)
        else:
            trainer = Trainer.create(cfg, run_path, quiet=args.quiet)
            if cfg.league.warm_start.enabled:
                trainer.warm_start()  # so that the first evaluation is of the cloned actors
            evaluate(trainer)
        summary = trainer.run(callback=evaluate, callback_every=args.eval_every * args.seeds)
    if summary.interrupted:  # Ctrl-C: checkpointed and saved as partial, not finished
        print(
            f"[{arm}] interrupted at {summary.total_frames // args.seeds:,} steps; the same "
            "command with --resume continues it",
            file=sys.stderr,
            flush=True,
        )
        raise SystemExit(130)
    return {
        "arm": arm + args.label,
        "overrides": {**ARMS[arm], **args.extra},
        "curve": curve,
        "wall_seconds": round(time.time() - t_start, 1),
        **({"resumed_at": resumed} if resumed else {}),
        "frames_per_second": round(summary.frames_per_second, 1),
    }


def mean_curve(arm: dict[str, Any], kind: str, outcome: str = "win") -> tuple[list, list, list]:
    steps, mean, spread = [], [], []
    for p in arm["curve"]:
        vals = [r[kind].get(outcome, float("nan")) for r in p["agents"].values()]
        steps.append(p["steps"])
        mean.append(float(np.mean(vals)))
        spread.append((float(np.min(vals)), float(np.max(vals))))
    return steps, mean, spread


def first_step(steps: list, values: list, at_least: float) -> int | None:
    """The first of ``steps`` whose value is ≥ ``at_least`` (None if none is)."""
    return next((s for s, v in zip(steps, values, strict=True) if v >= at_least), None)


def _evaluated(arm: dict[str, Any], kind: str) -> bool:
    """Whether every evaluation of the arm played every agent against ``kind``."""
    return all(kind in r for p in arm["curve"] for r in p["agents"].values())


def headline(arms: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for arm in arms:
        final = {k: round(mean_curve(arm, k)[1][-1], 3) for k in SCRIPTED}
        draws = {k: round(mean_curve(arm, k, "draw")[1][-1], 3) for k in SCRIPTED}
        steps, wins, _ = mean_curve(arm, "standing")
        first90 = first_step(steps, wins, 0.9)
        out[arm["arm"]] = {
            "final_win": final,
            "final_draw": draws,
            "steps_to_90_standing": first90,
            "steps": steps[-1],
            "frames_per_second": arm["frames_per_second"],
        }
    return out


def binomial_swing(p: float, n: int) -> float:
    """E|X − Y|/n for independent X, Y ~ Binomial(n, p): the mean change between two
    evaluations of n matches each of an agent whose true win share is p and does not move."""
    from scipy.stats import binom

    pmf = binom.pmf(np.arange(n + 1), n, p)
    k = np.arange(n + 1)
    return float(np.sum(np.outer(pmf, pmf) * np.abs(k[:, None] - k[None, :])) / n)


def swings(arms: list[dict[str, Any]], kind: str = "standing", since: int = 0) -> dict:
    """Per arm and agent, from step ``since`` on: the mean |change| of the win share against
    ``kind`` between consecutive evaluations, and what the evaluation's own binomial noise gives
    at the agent's mean share over those evaluations (:func:`binomial_swing`)."""
    out: dict[str, Any] = {}
    for arm in arms:
        curve = [p for p in arm["curve"] if p["steps"] >= since]
        if len(curve) < 2:
            continue
        per_agent = {}
        for agent in curve[0]["agents"]:
            wins = [p["agents"][agent][kind]["win"] for p in curve]
            n = int(curve[0]["agents"][agent][kind]["n"])
            share = float(np.mean(wins))
            per_agent[agent] = {
                "evaluations": len(wins),
                "mean_win": round(share, 3),
                "mean_abs_change": round(float(np.mean(np.abs(np.diff(wins)))), 3),
                "noise_only": round(binomial_swing(share, n), 3),
            }
        out[arm["arm"]] = per_agent
    return out


WINDOWS = ((300_000, 500_000), (550_000, 650_000), (700_000, 1_000_000))
"""The step windows (per agent, inclusive) over which RESULTS.md's tables average the win
shares against the standing opponent: the onset, the end of the schedules, the last 300k."""


# an evaluation runs once every agent has passed its mark, so it lands up to a round's steps
# after it (a few steps when the arm's agents also play each other)
EVAL_SLACK = 100


def _window_mean(arm: dict[str, Any], kind: str, lo: int, hi: int) -> float | None:
    """The agents' mean win share against ``kind`` over the evaluations at steps in [lo, hi]
    (by their marks: up to ``EVAL_SLACK`` steps past ``hi``); None if the arm has none there
    (or was never evaluated against ``kind``)."""
    if not _evaluated(arm, kind):
        return None
    steps, mean, _ = mean_curve(arm, kind)
    vals = [m for s, m in zip(steps, mean, strict=True) if lo <= s <= hi + EVAL_SLACK]
    return float(np.mean(vals)) if vals else None


def parse_windows(text: str) -> tuple[tuple[int, int], ...]:
    """Step windows written as RESULTS.md writes them, e.g. ``700k-1M,1.05M-1.5M``."""

    def steps(t: str) -> int:
        t = t.strip()
        scale = {"k": 1_000, "M": 1_000_000}.get(t[-1:], 1)
        try:
            return round(float(t[:-1] if scale > 1 else t) * scale)
        except ValueError:
            raise ValueError(f"--windows: {t!r} is not a step count (e.g. 700k, 1.5M)") from None

    windows = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        if not sep:
            raise ValueError(f"--windows: {part!r} is not a window LO-HI (e.g. 700k-1M)")
        window = (steps(lo), steps(hi))
        if window[0] > window[1]:
            raise ValueError(f"--windows: {part!r} ends before it starts")
        windows.append(window)
    return tuple(windows)


def _steps(n: int) -> str:
    """Steps as RESULTS.md writes them: 0, 250k, 1M, 1.5M."""
    if n == 0:
        return "0"
    return f"{n / 1e6:g}M" if n >= 1_000_000 else f"{round(n / 1000)}k"


def table(arms: list[dict[str, Any]], windows: tuple[tuple[int, int], ...] = WINDOWS) -> dict:
    """One row per arm (means over its agents): the first evaluation won against the standing
    opponent, the win share against it over each of ``windows``, against the random one from
    the first window's start to the last's end, against the charger over the last window, the
    first evaluation at ≥ 0.9 against the standing opponent, and the agents' last evaluation;
    and the rows as a markdown table (``markdown``), "–" where an arm has no evaluation."""
    rows = []
    lo, hi = windows[0][0], windows[-1][1]
    for arm in arms:
        steps, wins, _ = mean_curve(arm, "standing")
        agents = arm["curve"][-1]["agents"].values()
        rows.append(
            {
                "arm": arm["arm"],
                "agents": len(agents),
                "first_win": first_step(steps, wins, 1e-9),
                "standing": [_window_mean(arm, "standing", a, b) for a, b in windows],
                "random": _window_mean(arm, "random", lo, hi),
                "charger": _window_mean(arm, "charger", *windows[-1]),
                "first_90": first_step(steps, wins, 0.9),
                "last_steps": steps[-1],
                "last_standing": [round(r["standing"]["win"], 3) for r in agents],
            }
        )

    def cell(v: float | int | None, steps: bool = False) -> str:
        if v is None:
            return "–"
        return _steps(int(v)) if steps else f"{v:.3f}"

    head = [
        "arm",
        "agents",
        "first win",
        *(f"{_steps(a)}–{_steps(b)}" for a, b in windows),
        f"vs random, {_steps(lo)}–{_steps(hi)}",
        f"vs charger, {_steps(windows[-1][0])}–{_steps(windows[-1][1])}",
        "first ≥ 0.9",
        "last evaluation (per agent)",
    ]
    lines = ["| " + " | ".join(head) + " |", "|---" + "|---:" * (len(head) - 1) + "|"]
    for r in rows:
        cells = [
            r["arm"],
            str(r["agents"]),
            cell(r["first_win"], steps=True),
            *(cell(v) for v in r["standing"]),
            cell(r["random"]),
            cell(r["charger"]),
            cell(r["first_90"], steps=True),
            f"{_steps(r['last_steps'])}: " + " / ".join(f"{w:.2f}" for w in r["last_standing"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return {"rows": rows, "markdown": "\n".join(lines)}


def curve_table(arm: dict[str, Any]) -> str:
    """The arm's evaluations as a markdown table, one row per evaluation and each agent's
    value separated by " / ": win and draw shares against the standing opponent, the sampled
    policies' wins against it where the arm has them, and wins against the random one and the
    charger (the per-evaluation tables of RESULTS.md)."""
    kinds = [k for k in SCRIPTED if _evaluated(arm, k)]
    sampled = all("sampled" in p for p in arm["curve"])
    cols = [
        ("win vs standing", lambda p, a: p["agents"][a]["standing"]["win"]),
        ("draw vs standing", lambda p, a: p["agents"][a]["standing"]["draw"]),
    ]
    if sampled:
        cols.append(("sampled: win vs standing", lambda p, a: p["sampled"][a]["standing"]["win"]))
    cols += [
        (f"win vs {k}", lambda p, a, k=k: p["agents"][a][k]["win"])
        for k in kinds
        if k != "standing"
    ]
    agents = list(arm["curve"][0]["agents"])
    head = ["steps/agent", *(f"{name} ({' / '.join(agents)})" for name, _ in cols)]
    lines = ["| " + " | ".join(head) + " |", "|---:" * len(head) + "|"]
    for p in arm["curve"]:
        cells = [" / ".join(f"{get(p, a):.2f}" for a in agents) for _, get in cols]
        lines.append("| " + " | ".join([_steps(p["steps"]), *cells]) + " |")
    return "\n".join(lines)


def plot(arms: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SCRIPTED), figsize=(5 * len(SCRIPTED), 4), sharey=True)
    for ax, kind in zip(axes, SCRIPTED, strict=True):
        for arm in arms:
            steps, mean, spread = mean_curve(arm, kind)
            x = np.asarray(steps) / 1e6
            (line,) = ax.plot(x, mean, label=arm["arm"])
            ax.fill_between(
                x,
                [s[0] for s in spread],
                [s[1] for s in spread],
                color=line.get_color(),
                alpha=0.15,
            )
        ax.set_title(f"vs {kind}")
        ax.set_xlabel("environment steps per agent (millions)")
        ax.axhline(0.9, color="grey", lw=0.8, ls="--")
        ax.set_ylim(-0.02, 1.02)
    axes[0].set_ylabel("win rate (mean of seeds; band: min–max)")
    axes[-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def diagnose(
    run_path: str,
    agent: int,
    n: int = 16,
    seed: int = 100,
    sample: bool = False,
    opponent: str = "standing",
) -> dict[str, Any]:
    """What agent ``agent`` of a run does against the scripted ``opponent`` (standing by default;
    policy means, or sampled actions with ``sample``; on the game's platform), or the scripted
    charger's (``run_path`` ``"charger"``, the reference; or another scripted kind's, by name):
    every match's outcome and length, each
    lost match's last step, reason and closest torso–torso distance, and over time the
    torso–torso distance (the torsos touch at 0.5 m, the legs at ≈0.9 m), the agent's
    uprightness (its torso's up-axis z: 1 upright, < 0 tipped), both torsos' heights above their
    starting ones, and the opponent's distance from the centre (Chebyshev, as the square
    platform's edge counts it: out beyond 2.1 m), the share of the agent's action components at
    their bounds (|a| > 0.99) and their mean change from the previous step (0: a frozen posture;
    a gait changes them), means over the matches still running."""
    from poem.genotype import ant_genotype
    from poem.sim import rules
    from poem.sim.batch import MatchBatch
    from poem.sim.scripted import make_opponent

    if opponent not in SCRIPTED:
        raise ValueError(f"diagnose: opponent must be one of {SCRIPTED}, got {opponent!r}")
    rng = np.random.default_rng(seed)
    if run_path in SCRIPTED:
        from poem.sim.arena import SumoConfig

        cfg = SumoConfig()
        script = make_opponent(run_path, control_dt=cfg.physics.control_dt)

        def policy(obs: np.ndarray, t: int) -> np.ndarray:
            return script.act(obs, np.full(n, t), rng)
    else:
        from poem.analysis.runs import load_run

        run = load_run(run_path)
        cfg = run.config.sumo

        def policy(obs: np.ndarray, t: int) -> np.ndarray:
            return run.act(
                np.full(n, agent),
                obs,
                deterministic=not sample,
                episode_seeds=np.arange(n) + seed,
                steps=np.full(n, t),
            )

    other = make_opponent(opponent, control_dt=cfg.physics.control_dt)
    other_rng = np.random.default_rng([seed, 1])
    batch = MatchBatch(n, cfg)
    g = ant_genotype()
    obs = batch.reset(np.arange(n), [g] * n, [g] * n, np.arange(n) + seed)
    z_index = [batch.layout.free_qpos[s] + 2 for s in range(2)]
    z0 = batch.frame().qpos[:, z_index].copy()
    end = np.full(n, -1)
    outcome, reason = np.zeros(n, int), np.zeros(n, int)
    course: list[dict[str, float]] = []
    previous = np.zeros((n, batch.n_joints))
    closest = np.full(n, np.inf)  # each match's smallest torso–torso distance so far
    for t in range(cfg.max_steps):
        actions = np.zeros((n, 2, batch.n_joints))
        actions[:, 0] = policy(obs[:, 0], t)
        actions[:, 1] = other.act(obs[:, 1], np.full(n, t), other_rng)
        change = np.abs(actions[:, 0] - previous).mean(-1) if t else np.zeros(n)
        previous = actions[:, 0].copy()
        res = batch.step(actions)
        obs = res.obs
        st = batch._status
        d = np.linalg.norm(st.xy[:, 0] - st.xy[:, 1], axis=-1) if st is not None else closest
        closest = np.where(end < 0, np.minimum(closest, d), closest)
        newly = (res.terminated | res.truncated) & (end < 0)
        end[newly], outcome[newly], reason[newly] = t + 1, res.outcome[newly], res.reason[newly]
        live = end < 0
        if t % 20 == 0 and live.any() and st is not None:
            dz = batch.frame().qpos[live][:, z_index] - z0[live]
            course.append(
                {
                    "step": t + 1,
                    "running": int(live.sum()),
                    "distance": round(float(d[live].mean()), 3),
                    "own_up": round(float(st.up[live, 0].mean()), 3),
                    "own_dz": round(float(dz[:, 0].mean()), 3),
                    "opponent_dz": round(float(dz[:, 1].mean()), 3),
                    "opponent_from_centre": round(float(np.abs(st.xy[live, 1]).max(-1).mean()), 3),
                    "at_bounds": round(float((np.abs(actions[live, 0]) > 0.99).mean()), 3),
                    "action_change": round(float(change[live].mean()), 3),
                }
            )
        if not live.any():
            break
    names = [
        f"{rules.OUTCOME_NAMES[o]}/{rules.REASON_NAMES[r]}"
        for o, r in zip(outcome, reason, strict=True)
    ]
    return {
        "run": str(run_path),
        "agent": agent,
        "opponent": opponent,
        "sampled": sample,
        "matches": n,
        "outcomes": {k: names.count(k) for k in sorted(set(names))},
        "losses": sorted(
            (
                {
                    "step": int(end[i]),
                    "reason": rules.REASON_NAMES[reason[i]],
                    "closest": round(float(closest[i]), 3),
                }
                for i in np.flatnonzero(outcome == rules.Outcome.B_WINS)
            ),
            key=lambda loss: loss["step"],
        ),
        "mean_length": float(np.mean(np.where(end < 0, cfg.max_steps, end))),
        "course": course,
    }


def _value(text: str) -> Any:
    return configtools.parse_yaml(text)  # as poem train --set reads it


def main() -> dict[str, Any]:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="spot check within 60 s")
    ap.add_argument(
        "--diagnose",
        metavar="RUN",
        help="no training: what agent --agent of this "
        "run (e.g. a --keep directory's arm) does against a scripted opponent (--opponent); "
        "'charger' (or 'standing', 'random'): what that scripted ant does there",
    )
    ap.add_argument("--agent", type=int, default=0, help="with --diagnose")
    ap.add_argument(
        "--opponent",
        default="standing",
        choices=SCRIPTED,
        help="with --diagnose: the scripted opponent",
    )
    ap.add_argument("--arms", default=",".join(ARMS), help="comma-separated arms")
    ap.add_argument("--seeds", type=int, default=2, help="agents (seeds) per arm")
    ap.add_argument("--steps", type=int, default=2_000_000, help="environment steps per agent")
    ap.add_argument("--eval-every", type=int, default=100_000, help="steps per agent")
    ap.add_argument("--eval-matches", type=int, default=20, help="matches per scripted kind")
    ap.add_argument(
        "--eval-sample",
        action="store_true",
        help="also evaluate with actions sampled from the policies (each point's 'sampled'); "
        "with --diagnose: the agent's sampled actions instead of its means",
    )
    ap.add_argument("--matches", type=int, default=8, help="concurrent training matches")
    ap.add_argument("--json", default="benchmarks/results/learn_to_push.json")
    ap.add_argument("--merge", nargs="+", help="merge these JSON results (no training)")
    ap.add_argument(
        "--swings",
        nargs="+",
        metavar="JSON",
        help="no training: how much these results' win shares against the standing opponent "
        "change between evaluations, against the evaluations' binomial noise (--since)",
    )
    ap.add_argument("--since", type=int, default=0, help="with --swings: from this step on")
    ap.add_argument(
        "--table",
        nargs="+",
        metavar="JSON",
        help="no training: a markdown table of these results' arms (win shares against the "
        "standing opponent over the step windows of RESULTS.md, against the random one and the "
        "charger, the first evaluation at >= 0.9)",
    )
    ap.add_argument(
        "--windows",
        metavar="LO-HI,…",
        help="with --table: the step windows against the standing opponent (default "
        "300k-500k,550k-650k,700k-1M; random is averaged over all of them, the charger over "
        "the last)",
    )
    ap.add_argument(
        "--curves",
        action="store_true",
        help="with --table: also every arm's evaluations, one table per arm",
    )
    ap.add_argument("--quiet", action="store_true", help="no training progress lines")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="config override for every arm (YAML value), e.g. hparams.entropy_cost=1e-3",
    )
    ap.add_argument("--keep", metavar="DIR", help="keep the arms' run directories here")
    ap.add_argument("--label", default="", help="suffix of the arm names in the results")
    ap.add_argument(
        "--resume",
        action="store_true",
        help="with --keep and the same --json: keep the arms that --json holds "
        "complete, continue the others from their last checkpoint",
    )
    args = ap.parse_args()
    if args.diagnose:
        result = {
            "benchmark": "learn_to_push.diagnose",
            **diagnose(args.diagnose, args.agent, sample=args.eval_sample, opponent=args.opponent),
        }
        for point in result["course"]:
            print(json.dumps(point), file=sys.stderr)
        print(
            json.dumps(
                {k: v for k, v in result.items() if k != "course"}
                | {"course_last": result["course"][-1] if result["course"] else None}
            )
        )
        return result
    if args.swings:
        arms = [a for f in args.swings for a in json.loads(Path(f).read_text())["arms"]]
        result = {"benchmark": "learn_to_push.swings", "since": args.since}
        result["arms"] = swings(arms, since=args.since)
        print(json.dumps(result))
        return result
    if args.table:
        arms = [a for f in args.table for a in json.loads(Path(f).read_text())["arms"]]
        try:
            windows = parse_windows(args.windows) if args.windows else WINDOWS
        except ValueError as e:
            ap.error(str(e))
        result = {"benchmark": "learn_to_push.table", **table(arms, windows)}
        print(result["markdown"], file=sys.stderr)
        if args.curves:
            result["curves"] = {a["arm"]: curve_table(a) for a in arms}
            for name, md in result["curves"].items():
                print(f"\n{name}\n\n{md}", file=sys.stderr)
        print(json.dumps(result))
        return result
    args.extra = {k: _value(v) for k, v in (s.split("=", 1) for s in args.set)}
    if args.quick:
        args.arms, args.steps, args.eval_every, args.eval_matches = "baseline", 6_000, 3_000, 2
        args.json = os.path.join(tempfile.mkdtemp(), "learn_to_push.json")
    out_path = Path(args.json)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    if args.merge:
        arms = [a for f in args.merge for a in json.loads(Path(f).read_text())["arms"]]
        meta = dict(json.loads(Path(args.merge[0]).read_text())["meta"])
        # the first file's --set overrides need not be the others': every arm keeps its own
        meta["overrides_all_arms"] = "merged: see each arm's overrides"
    else:
        names = [a for a in args.arms.split(",") if a]
        bad = [a for a in names if a not in ARMS]
        if bad:
            ap.error(f"unknown arms {bad}; choose from {list(ARMS)}")
        meta = {
            "overrides_all_arms": args.extra,
            "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
            "python": platform.python_version(),
            "date": datetime.date.today().isoformat(),
            "seeds": args.seeds,
            "steps": args.steps,
            "eval_every": args.eval_every,
            "eval_matches": args.eval_matches,
            "matches": args.matches,
            "base": "laptop preset learner; body-fixed agents; no evolution; scripted "
            "opponents standing/random/charger uniformly (selfplay: none)",
        }
        if args.resume and not args.keep:
            ap.error("--resume needs --keep DIR (where the arms' checkpoints are)")
        before = {}
        if args.resume and out_path.exists():
            before = {a["arm"]: a for a in json.loads(out_path.read_text())["arms"]}
        arms = []
        for name in names:
            prev = before.get(name + args.label)
            if prev is not None and not prev.get("partial"):
                arms.append(prev)  # finished before
                continue

            def save(partial: dict[str, Any], done: list = arms) -> None:
                out_path.write_text(json.dumps({"meta": meta, "arms": [*done, partial]}, indent=1))

            arms.append(run_arm(name, args, save, previous=prev))
            out_path.write_text(json.dumps({"meta": meta, "arms": arms}, indent=1))
    out_path.write_text(json.dumps({"meta": meta, "arms": arms}, indent=1))
    plot(arms, out_path.with_suffix(".png"))
    result = {
        "benchmark": "learn_to_push",
        **meta,
        "json": str(out_path),
        "png": str(out_path.with_suffix(".png")),
        "arms": headline(arms),
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
