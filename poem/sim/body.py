"""Genotype → MuJoCo body, built with ``mujoco.MjSpec`` (no XML templates).

The geometric convention (DESIGN.md "The genotype"; paper Appendix 5, Fig. 3)
==========================================================================

Every part has a local frame. A **capsule** extends along its local +z from its frame origin
(where the hinge to its parent sits) to ``z = scale·length``, radius ``scale·radius``. A **sphere**
is centred on its frame origin. The hinge attaching a part to its parent turns about the
part's local **x** axis — the same axis as the edge's x-rotation — with range
``±joint_limit`` around the rest pose the edge defines.

An edge places its child in an **attachment frame** on the parent, then rotates it:
``R_child = R_attach · Rx(x_rotation) · Ry(y_rotation) · Rz(z_rotation)`` (intrinsic x-y-z).

* Sphere parent of radius r: ``parent_position`` p is the polar fraction from the top pole
  (polar angle φ = π·p; 0.5 is the equator) and ``parent_rotation`` θ the azimuth around the
  vertical axis. The attachment point is r·n̂ with n̂ = (sinφ cosθ, sinφ sinθ, cosφ); the frame's
  axes are x = east (direction of growing θ), y = −n̂ (inward normal), z = north (the meridian
  tangent towards the top pole)::

             z (north, up at the equator)
             ▲
             │   x (east)
             │  ↗
      torso ─┼────▶  −y = n̂ (outward)  → child capsule along here when x_rot = z_rot = π/2
             │

  With the ant's hip values (x = π/2, z = π/2) the child's +z (its long axis) is n̂: the upper
  leg points radially outwards in the horizontal plane, and its hinge axis (local x) is vertical:
  a **yaw hip**.
* Capsule parent of (scaled) length L: ``parent_position`` p is the fraction along the parent's
  long axis (1.0 = its far end, on the axis) and ``parent_rotation`` ψ the rotation of the
  attachment frame about that axis: ``R_attach = Rz(ψ)``, origin (0, 0, p·L).
  With the ant's knee values (ψ = −π/2, x = π/4) the lower leg leaves the end of the upper leg
  tilted 45° **downwards**, and its hinge axis is horizontal and perpendicular to the leg: a
  **knee** bending the lower leg up and down.
* ``scale`` multiplies the child's radius and length (not its descendants').
* ``reflection``: the child (with its whole subtree) is expressed twice, once as specified and
  once mirrored across the parent's x–z plane (y → −y, M = diag(1, −1, 1)): every point of the
  mirrored subtree is the mirror image M·x of the corresponding point of the original, whatever
  the edge values below the reflected edge are. For the ant, front legs at azimuth ±3π/4 and
  rear legs at ±π/4: the four diagonals. (The paper says the "Z-Y plane", which would map 3π/4
  onto π/4 and stack front and rear legs; DESIGN.md notes this inconsistency — we mirror
  left/right.)

  MuJoCo frames are rotations, so a mirrored part's frame is its mirror image composed with a
  local reflection that leaves its shape alone (capsules lie along local z): y → −y for the
  part at the reflected edge (frame M·R·M relative to the parent, position M·p), x → −x for
  every part below it. Hence the joints: the reflected edge's own hinge (the hips) turns about
  the mirror image of the original's axis as a plain vector — one action value turns a leg and
  its mirror the same way around the world z axis — while every hinge below it (the knees)
  moves as the mirror image of the original's motion: one action value bends both knees down.
  ``PhysicsConfig.mirror = "edge"`` is poem ≤ 0.2's expression, kept so that runs made by it
  resume and replay as they trained: only the part at the reflected edge was mirrored and the
  parts below it kept their unmirrored local frames, which for the body-fixed ant is the same
  body but once a knee's ``parent_rotation`` or ``y_rotation``/``z_rotation`` leaves its
  body-fixed value turns the mirrored lower legs the other way round (a pinwheel, not a mirror).

Top view of the body-fixed ant (hips on the torso's equator, legs on the diagonals)::

        front_hip (3π/4)  ↖       ↗  rear_hip (π/4)
                             torso               → +x
        front_hip_m (−3π/4) ↙       ↘  rear_hip_m (−π/4)

The names are the genotype's (its edges "front hip" and "rear hip"); they do not follow the
match's heading: each ant starts with its torso's +x axis pointing at the opponent
(:func:`poem.sim.rules.sample_start`), so the ``rear_*`` legs (azimuth ±π/4) lead and the
``front_*`` legs (±3π/4) trail. Read the Shapley attributions of front/rear parameters that way.

Bodies are named ``<prefix><path>`` where the path joins edge instances with ``.``, and a
mirrored instance carries the suffix ``_m``: ``a/front_hip``, ``a/front_hip_m.knee``. Each hinge
joint and its motor take the name of the body they move. End effectors are sites
``<body>.tip`` at the far end of every leaf capsule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import mujoco
import numpy as np

from poem.genotype.schema import Edge, Genotype, Node

MIRROR = np.diag([1.0, -1.0, 1.0])
MIRROR_X = np.diag([-1.0, 1.0, 1.0])  # the local reflection of parts below a reflected edge
MIRROR_MODES = ("subtree", "edge")


@dataclass(frozen=True)
class PhysicsConfig:
    """Physical constants the paper does not give (one place; DESIGN.md "Density").

    RoboSumo's values are the starting point (gear 150, damping 1, armature 1, friction 1,
    density 13 kg/m³). The paper's "unit density" cannot mean MuJoCo's 1000 kg/m³ with gear 150
    (a >100 kg ant that barely moves); density is a constant chosen together with the gear.
    """

    density: float = 13.0
    """kg/m³ of every part (RoboSumo: 13 → the body-fixed ant weighs ≈1.5 kg)."""
    gear: float = 150.0
    """Motor gear: torque (N·m) at |action| = 1."""
    joint_damping: float = 1.0
    """N·m·s/rad on every hinge."""
    joint_armature: float = 1.0
    """kg·m² rotor inertia added to every hinge (stabilises the stiff, light legs)."""
    friction: float = 1.0
    """Sliding friction coefficient of every geom."""
    timestep: float = 0.005
    """Physics step, seconds."""
    frame_skip: int = 5
    """Physics steps per control step (control period = timestep·frame_skip = 25 ms)."""
    integrator: str = "implicitfast"
    """MuJoCo integrator: euler, implicit, implicitfast or RK4."""
    mirror: str = "subtree"
    """How a reflected edge is expressed: ``subtree`` (the whole subtree mirrored) or ``edge``
    (poem ≤ 0.2, whose saved runs load with it; see the module docstring)."""

    def __post_init__(self) -> None:
        for name in ("density", "gear", "timestep", "friction"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"PhysicsConfig.{name} must be > 0, got {v!r}")
        for name in ("joint_damping", "joint_armature"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"PhysicsConfig.{name} must be finite and >= 0, got {v!r}")
        if self.mirror not in MIRROR_MODES:
            raise ValueError(f"PhysicsConfig.mirror {self.mirror!r} is not one of {MIRROR_MODES}")
        if self.frame_skip < 1:
            raise ValueError(f"PhysicsConfig.frame_skip must be >= 1, got {self.frame_skip!r}")
        if self.integrator not in INTEGRATORS:
            raise ValueError(
                f"PhysicsConfig.integrator {self.integrator!r} is not one of {sorted(INTEGRATORS)}"
            )

    @property
    def control_dt(self) -> float:
        return self.timestep * self.frame_skip


INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
}


@dataclass(frozen=True)
class PartInstance:
    """One expressed part: where it sits relative to its parent instance (for tests and viz)."""

    path: str
    node: str
    parent_path: str | None
    pos: np.ndarray  # (3,) in the parent's frame
    rot: np.ndarray  # (3, 3) parent-from-child rotation
    radius: float
    length: float | None
    joint_limit: float | None
    mirrored: bool


@dataclass(frozen=True)
class BodyLayout:
    """Names of what an expressed body exposes (without the prefix)."""

    root: str
    joints: tuple[str, ...]
    end_effectors: tuple[str, ...]  # site names
    parts: tuple[PartInstance, ...] = field(repr=False)


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def attachment_frame(
    parent: Node, parent_scale: float, edge: Edge
) -> tuple[np.ndarray, np.ndarray]:
    """(origin (3,), rotation (3,3)) of the attachment frame in the parent part's frame."""
    if parent.shape == "sphere":
        r = parent.radius * parent_scale
        phi = math.pi * edge.parent_position
        th = edge.parent_rotation
        n = np.array([math.sin(phi) * math.cos(th), math.sin(phi) * math.sin(th), math.cos(phi)])
        east = np.array([-math.sin(th), math.cos(th), 0.0])
        north = np.cross(east, -n)
        return r * n, np.column_stack([east, -n, north])
    assert parent.length is not None
    length = parent.length * parent_scale
    return np.array([0.0, 0.0, edge.parent_position * length]), _rz(edge.parent_rotation)


class _Placement(NamedTuple):
    """An edge instance relative to its parent part, with the placements below it."""

    name: str
    pos: np.ndarray
    rot: np.ndarray
    child: Node
    edge: Edge
    below: tuple[_Placement, ...]
    reflected: bool = False  # the mirrored copy made by a reflected edge


def _mirrored(items: tuple[_Placement, ...], parent_l: np.ndarray) -> tuple[_Placement, ...]:
    """The placements below a reflected copy: every (q, S) becomes (L_p·q, L_p·S·M_x), with the
    parent's local reflection L_p = M right below the copy and M_x deeper."""
    return tuple(
        p._replace(
            pos=parent_l @ p.pos,
            rot=parent_l @ p.rot @ MIRROR_X,
            below=_mirrored(p.below, MIRROR_X),
        )
        for p in items
    )


def expand(genotype: Genotype, mirror: str = "subtree") -> tuple[PartInstance, ...]:
    """Expand the genotype graph into part instances (depth first, mirrored copies after).

    ``mirror``: ``PhysicsConfig.mirror`` (see the module docstring). A reflected edge's copy
    is its counterpart's whole expansion conjugated by the mirror: the copy itself sits at
    (M·q, M·S·M) for the edge's placement (q, S), and with ``subtree`` every placement below it,
    nested reflections included, becomes (L_p·q, L_p·S·M_x) with L_p = M right below the copy
    and M_x deeper (frames are rotations: M_x is the local reflection that leaves a capsule
    along z alone, and makes a hinge about local x move as the mirror image of its
    counterpart's). With ``edge`` the placements below the copy stay as they are.
    """
    if mirror not in MIRROR_MODES:
        raise ValueError(f"expand: mirror {mirror!r} is not one of {MIRROR_MODES}")
    root = genotype.root
    parts = [
        PartInstance(
            "torso" if root.name == "torso" else root.name,
            root.name,
            None,
            np.zeros(3),
            np.eye(3),
            root.radius,
            root.length,
            None,
            False,
        )
    ]

    def placements(parent: Node, parent_scale: float) -> tuple[_Placement, ...]:
        out: list[_Placement] = []
        for edge in genotype.out_edges(parent.name):
            child = genotype.node(edge.child)
            origin, r_att = attachment_frame(parent, parent_scale, edge)
            rot = r_att @ _rx(edge.x_rotation) @ _ry(edge.y_rotation) @ _rz(edge.z_rotation)
            below = placements(child, edge.scale)
            out.append(_Placement(edge.name, origin, rot, child, edge, below))
            if edge.reflection:
                out.append(
                    _Placement(
                        edge.name + "_m",
                        MIRROR @ origin,
                        MIRROR @ rot @ MIRROR,
                        child,
                        edge,
                        below if mirror == "edge" else _mirrored(below, MIRROR),
                        reflected=True,
                    )
                )
        return tuple(out)

    def emit(parent_path: str, items: tuple[_Placement, ...]) -> None:
        for p in items:
            path = p.name if parent_path == parts[0].path else f"{parent_path}.{p.name}"
            length = p.child.length
            parts.append(
                PartInstance(
                    path,
                    p.child.name,
                    parent_path,
                    p.pos,
                    p.rot,
                    p.child.radius * p.edge.scale,
                    None if length is None else length * p.edge.scale,
                    p.child.joint_limit,
                    p.reflected,
                )
            )
            emit(path, p.below)

    emit(parts[0].path, placements(root, 1.0))
    return tuple(parts)


def add_body(
    spec: mujoco.MjSpec,
    genotype: Genotype,
    *,
    prefix: str = "",
    physics: PhysicsConfig = PhysicsConfig(),
    pos: tuple[float, float, float] = (0.0, 0.0, 1.0),
    contype: int = 1,
    conaffinity: int = 1,
    rgba: tuple[float, float, float, float] = (0.8, 0.6, 0.4, 1.0),
) -> BodyLayout:
    """Add the body expressed by ``genotype`` to ``spec`` under the world, with a free joint.

    Adds one hinge joint and one motor (``gear`` N·m per unit control, control in [−1, 1]) per
    non-root part. Returns the names (without ``prefix``) of the root, joints and end effectors.
    """
    parts = expand(genotype, physics.mirror)
    bodies: dict[str, mujoco.MjsBody] = {}
    joints: list[str] = []
    tips: list[str] = []
    has_children = {p.parent_path for p in parts}

    def geom_kwargs() -> dict:
        return dict(
            density=physics.density,
            friction=[physics.friction, 0.005, 0.0001],
            contype=contype,
            conaffinity=conaffinity,
            condim=3,
            rgba=list(rgba),
        )

    for p in parts:
        if p.parent_path is None:
            b = spec.worldbody.add_body(name=prefix + p.path, pos=list(pos))
            b.add_freejoint(name=prefix + p.path)
        else:
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(p.rot).ravel())
            b = bodies[p.parent_path].add_body(
                name=prefix + p.path, pos=p.pos.tolist(), quat=quat.tolist()
            )
            assert p.joint_limit is not None
            b.add_joint(
                name=prefix + p.path,
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=[1.0, 0.0, 0.0],
                range=[-p.joint_limit, p.joint_limit],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                damping=physics.joint_damping,
                armature=physics.joint_armature,
            )
            joints.append(p.path)
        bodies[p.path] = b
        if p.length is None:
            b.add_geom(
                name=prefix + p.path,
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[p.radius, 0, 0],
                **geom_kwargs(),
            )
        else:
            b.add_geom(
                name=prefix + p.path,
                type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                fromto=[0, 0, 0, 0, 0, p.length],
                size=[p.radius, 0, 0],
                **geom_kwargs(),
            )
            if p.path not in has_children:
                b.add_site(
                    name=prefix + p.path + ".tip",
                    pos=[0, 0, p.length + p.radius],
                    size=[0.02, 0, 0],
                )
                tips.append(p.path + ".tip")
    for j in joints:
        spec.add_actuator(
            name=prefix + j,
            target=prefix + j,
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gear=[physics.gear, 0, 0, 0, 0, 0],
            ctrlrange=[-1.0, 1.0],
            ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
    return BodyLayout(parts[0].path, tuple(joints), tuple(tips), parts)


def body_model(
    genotype: Genotype, physics: PhysicsConfig = PhysicsConfig(), floor: bool = True
) -> mujoco.MjModel:
    """A model of one body standing on a floor (for tests, pictures and mass/size summaries)."""
    spec = new_spec(physics)
    if floor:
        spec.worldbody.add_geom(
            name="floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[5, 5, 0.1],
            friction=[physics.friction, 0.005, 0.0001],
        )
    add_body(
        spec, genotype, physics=physics, pos=(0.0, 0.0, standing_height(genotype, physics.mirror))
    )
    return spec.compile()


def new_spec(physics: PhysicsConfig) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.option.timestep = physics.timestep
    spec.option.integrator = INTEGRATORS[physics.integrator]
    spec.compiler.autolimits = True
    spec.compiler.degree = False  # all genotype angles are radians
    # MuJoCo's automatic reset stays on: mj_step checks qpos, qvel and qacc and, on a NaN or
    # huge value, resets to qpos0 before the next collision detection. Stepping a non-finite
    # state instead crashes mujoco 4.1.0 (a segfault in box-capsule collision; see
    # tests/sim/test_blow_up_subprocess.py), so a blow-up is recognised by the warning counters
    # that each reset raises (BLOW_UP_WARNINGS), which the match rules turn into an UNSTABLE draw.
    return spec


BLOW_UP_WARNINGS = (
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
)
"""The MuJoCo warnings whose counters rise when mj_step finds a diverged state and resets it."""


def body_sizes(genotype: Genotype, mirror: str = "subtree") -> tuple[int, int]:
    """(hinges, end effectors) of the expressed body, as :func:`add_body` builds it: a hinge per
    non-root part, an end effector per capsule part with no child (the ant: (8, 4))."""
    parts = expand(genotype, mirror)
    parents = {p.parent_path for p in parts}
    tips = sum(1 for p in parts[1:] if p.length is not None and p.path not in parents)
    return len(parts) - 1, tips


def standing_height(genotype: Genotype, mirror: str = "subtree") -> float:
    """Height of the root above the ground at which the body's lowest point just touches it."""
    zmin = 0.0
    world: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for p in expand(genotype, mirror):
        if p.parent_path is None:
            world[p.path] = (np.zeros(3), np.eye(3))
            zmin = min(zmin, -p.radius)
            continue
        pp, pr = world[p.parent_path]
        pos, rot = pp + pr @ p.pos, pr @ p.rot
        world[p.path] = (pos, rot)
        end = pos + rot @ np.array([0, 0, p.length or 0.0])
        zmin = min(zmin, pos[2] - p.radius, end[2] - p.radius)
    return -zmin + 0.01


def body_summary(genotype: Genotype, physics: PhysicsConfig = PhysicsConfig()) -> dict[str, float]:
    """Mass (kg), width and height (m, of the standing rest pose) — what the paper reports."""
    model = body_model(genotype, physics, floor=False)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    for g in range(model.ngeom):
        c = data.geom_xpos[g]
        r = model.geom_size[g, 0]
        if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            axis = data.geom_xmat[g].reshape(3, 3)[:, 2] * model.geom_size[g, 1]
            pts = [c - axis, c + axis]
        else:
            pts = [c]
        for q in pts:
            lo = np.minimum(lo, q - r)
            hi = np.maximum(hi, q + r)
    return {
        "mass": float(model.body_subtreemass[1]),
        "width": float(max(hi[0] - lo[0], hi[1] - lo[1])),
        "height": float(hi[2] - lo[2]),
    }
