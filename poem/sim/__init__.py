"""Genotype → MuJoCo body, the sumo arena, its rules, and two env APIs over the same rules."""

from poem.sim.arena import ArenaConfig, ModelCache, RewardConfig, SumoConfig, build_match
from poem.sim.batch import MatchBatch
from poem.sim.body import PhysicsConfig, add_body, body_model, body_summary, expand
from poem.sim.env import SumoEnv
from poem.sim.rules import observation_layout, observation_size

__all__ = [
    "ArenaConfig",
    "MatchBatch",
    "ModelCache",
    "PhysicsConfig",
    "RewardConfig",
    "SumoConfig",
    "SumoEnv",
    "add_body",
    "body_model",
    "body_summary",
    "build_match",
    "expand",
    "observation_layout",
    "observation_size",
]
