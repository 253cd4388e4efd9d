"""The size of a body as the paper reports it (§3.1: "15% wider and 6% higher (thus 25% heavier),
and has a lower center of gravity").

:func:`body_summary` extends :func:`poem.sim.body.body_summary` (mass, and width and height of
the rest pose) by the centre of mass's height above the platform in the rest pose. The rest
pose is the compiled body at its reference joint angles (every hinge at 0, the knees bending the
lower legs down as the genotype places them), standing with its lowest point on the platform,
as :func:`poem.sim.body.body_model` builds it; the centre of mass is MuJoCo's
(``data.subtree_com`` of the torso, i.e. of the whole body, all parts at the density of
``physics``). Light on imports (MuJoCo and the body builder only), so plots and the report can
use it.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from poem.genotype import Genotype, relative_change
from poem.sim.body import PhysicsConfig, body_model
from poem.sim.body import body_summary as _sim_body_summary

SUMMARY_KEYS: tuple[str, ...] = ("mass", "width", "height", "centre_of_mass_height")
"""The keys of :func:`body_summary`: kg, m, m, m."""


def centre_of_mass_height(genotype: Genotype, physics: PhysicsConfig | None = None) -> float:
    """Height (m) of the body's centre of mass above its lowest point in the rest pose, i.e.
    above the platform the body stands on (see the module docstring)."""
    physics = PhysicsConfig() if physics is None else physics
    model = body_model(genotype, physics, floor=False)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    lowest = np.inf
    for g in range(model.ngeom):
        c = data.geom_xpos[g]
        r = float(model.geom_size[g, 0])
        z = float(c[2])
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half = float(abs(data.geom_xmat[g].reshape(3, 3)[2, 2]) * model.geom_size[g, 1])
            z -= half
        lowest = min(lowest, z - r)
    return float(data.subtree_com[1][2] - lowest)


def body_summary(genotype: Genotype, physics: PhysicsConfig | None = None) -> dict[str, float]:
    """``mass`` (kg), ``width``, ``height`` (m, extent of the rest pose; see
    :func:`poem.sim.body.body_summary`) and ``centre_of_mass_height`` (m, of the rest pose, above
    the platform)."""
    physics = PhysicsConfig() if physics is None else physics
    out = dict(_sim_body_summary(genotype, physics))
    out["centre_of_mass_height"] = centre_of_mass_height(genotype, physics)
    return out


def body_change(
    original: Genotype, evolved: Genotype, physics: PhysicsConfig | None = None
) -> dict[str, Any]:
    """How ``evolved`` differs from ``original``: width, height (m), mass (kg) and the centre of
    mass's height above the platform (m, ``centre_of_mass_height``) of each rest pose
    (:func:`poem.analysis.morphology.body_summary`) and their relative changes (paper §3.1:
    "15% wider, 6% higher, 25% heavier … a lower center of gravity"), and the relative change of
    every mutable parameter (0 where the original value is 0)."""
    physics = PhysicsConfig() if physics is None else physics
    so, se = body_summary(original, physics), body_summary(evolved, physics)
    rel = relative_change(evolved, original)
    return {
        "original": so,
        "evolved": se,
        "relative": {k: (se[k] - so[k]) / so[k] for k in SUMMARY_KEYS},
        "parameters": {
            name: float(r) for name, r in zip(evolved.parameter_names, rel, strict=True)
        },
    }
