"""Body-fixed genotypes: the paper's ant (Tables 1 and 2) and RoboSumo's six-legged "bug".

The ant has 3 nodes and 3 edges (paper Fig. 2c)::

    torso (sphere) ──front_hip (reflected)──▶ upper_leg ──knee──▶ lower_leg
           └────────rear_hip  (reflected)──▶ upper_leg

Both hip edges point to the same ``upper_leg`` node and the knee edge leaves it, so the same two
leg nodes serve all four legs; reflection doubles each hip, giving 4 legs and 8 hinges.
"""

from __future__ import annotations

import math

from poem.genotype.schema import Edge, Genotype, Node

PI = math.pi


def ant_genotype() -> Genotype:
    """The body-fixed ant of the paper (Tables 1–2); it is its own reference (bounds ±10%)."""
    nodes = (
        Node("torso", "sphere", radius=0.2),
        Node("upper_leg", "capsule", radius=0.08, length=0.28, joint_limit=0.52),
        Node("lower_leg", "capsule", radius=0.08, length=0.56, joint_limit=0.35),
    )
    edges = (
        Edge("front_hip", "torso", "upper_leg", PI / 2, 0.0, PI / 2, 1.0, 0.5, 3 * PI / 4, True),
        Edge("rear_hip", "torso", "upper_leg", PI / 2, 0.0, PI / 2, 1.0, 0.5, PI / 4, True),
        Edge("knee", "upper_leg", "lower_leg", PI / 4, 0.0, 0.0, 1.0, 1.0, -PI / 2, False),
    )
    return Genotype.create(nodes, edges)


ANT_PARAMETER_NAMES: tuple[str, ...] = ant_genotype().parameter_names
"""The ant's 25 mutable parameters in vector order."""


def bug_genotype() -> Genotype:
    """A six-legged body in the spirit of RoboSumo's "bug": a different graph, same conventions.

    Three reflected hip edges (front, middle, rear) share one upper-leg node; 6 legs, 12 hinges.
    """
    nodes = (
        Node("torso", "sphere", radius=0.22),
        Node("thigh", "capsule", radius=0.06, length=0.22, joint_limit=0.5),
        Node("shin", "capsule", radius=0.06, length=0.42, joint_limit=0.4),
    )
    edges = (
        Edge("front_hip", "torso", "thigh", PI / 2, 0.0, PI / 2, 1.0, 0.5, PI / 4, True),
        Edge("middle_hip", "torso", "thigh", PI / 2, 0.0, PI / 2, 1.0, 0.5, PI / 2, True),
        Edge("rear_hip", "torso", "thigh", PI / 2, 0.0, PI / 2, 1.0, 0.5, 3 * PI / 4, True),
        Edge("knee", "thigh", "shin", PI / 4, 0.0, 0.0, 1.0, 1.0, -PI / 2, False),
    )
    return Genotype.create(nodes, edges)


BODIES = {"ant": ant_genotype, "bug": bug_genotype}
"""The built-in body-fixed genotypes by name (``sumo.body``)."""
