"""Stage two's plant: the planar walker with two feet, so that a step is a foot that swings and lands.

Bodies (all motion in the world x-z plane, x forward, z up; no joint between them):

- ``body`` (mass m1): a point mass on two prismatic joints from the world, ``body_x`` (through a
  massless ``body_slider``) and ``body_z``.
- ``foot_0`` and ``foot_1`` (mass m2 each): the flat sole of stage one (`walker.add_sole`: heel and
  toe spheres, the frame origin at the ankle, the centre of mass there), each on its own
  `PlanarJoint` to the world (x, z and pitch), in planes at y = FOOT_PLANES across the sagittal plane,
  so that the two feet never touch each other.

Every body moves in world Cartesian coordinates about its own centre of mass, so the mass matrix
is constant and diagonal: no Coriolis or centripetal terms, which the discrete plant would evaluate
with the velocities at the start of its step (see `walker`: they made the sticking CoM's error first
order in the time step for a polar leg).

The legs are massless, so they are forces, not bodies (the plant's applied generalized force
input). The stance leg acts between the body and the stance foot: the force F on the body at its
centre and, by the massless leg's balance, -F at the ankle plus the torque -tau_joint on the foot,
tau_joint = height F_x - delta F_z (about +y): exactly the force system of stage one's leg joints
(`walker` module), from the same law (`stance_leg`). The swing foot is moved by a force from the
world (`swing`): the LIPM's swing leg has no mass, and here too its reaction on the body is left
out, so that the body feels the stance leg only, as in the LIPM; the swing foot itself has the
mass m2 (it becomes the stance foot when it lands) and is driven along its trajectory by a PD
with feedforward that carries its weight.

`StanceAdapter` (in `stance`) decides which foot is the stance foot, from the contact forces.
Ground and contact model: `walker` (one box per friction zone; discrete point contact solved by
SAP with the "lagged" approximation). The separate trees regularize friction on their own: the
biped's standing slides are slightly closer to the LIPM's than stage one's (docs/drake.md §9).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from pydrake.geometry import Sphere
from pydrake.math import RigidTransform
from pydrake.multibody.tree import PlanarJoint, PrismaticJoint, SpatialInertia, UnitInertia

from drake_slip.hybrid import WalkerState
from drake_slip.multibody.walker import (
    ContactSettings,
    LegGeometry,
    add_ground,
    add_plant,
    add_sole,
    sagittal_frame,
)
from drake_slip.params import Terrain, WalkerParams
from drake_slip.validation import require_finite

FOOT_PLANES = (0.05, -0.05)  # [m] y of foot_0's and foot_1's planes (the body moves at y = 0)
FOOT_NAMES = ("foot_0", "foot_1")


class FootIndices(NamedTuple):
    """Where one foot's coordinates sit in the plant's state [q, v]."""

    x: int  # ankle x [m]
    z: int  # ankle z [m]
    pitch: int  # planar joint angle [rad], about world -y: the foot's pitch about +y is -pitch
    x_dot: int
    z_dot: int
    pitch_dot: int


class BipedIndices(NamedTuple):
    """Where the biped's coordinates sit in the plant's state [q, v] (and, minus nq, in v)."""

    body_x: int
    body_z: int
    body_x_dot: int
    body_z_dot: int
    feet: tuple  # FootIndices of foot_0, foot_1
    nq: int


class BipedPlant(NamedTuple):
    """The two-footed plant, its SceneGraph and what the walker's other systems need to know."""

    plant: object  # MultibodyPlant
    scene_graph: object  # SceneGraph
    params: WalkerParams
    terrain: Terrain
    contact: ContactSettings
    body: object  # RigidBody
    feet: tuple  # RigidBody foot_0, foot_1
    indices: BipedIndices
    ground: tuple  # GeometryId per friction zone, in Terrain.zones() order


def add_biped_plant(
    builder, *, params: WalkerParams, terrain: Terrain, contact: ContactSettings | None = None
) -> BipedPlant:
    """Add the two-footed walker's MultibodyPlant and SceneGraph to `builder` (finalized)."""
    contact = contact if contact is not None else ContactSettings()
    for name, value, kind in (("params", params, WalkerParams), ("terrain", terrain, Terrain),
                              ("contact", contact, ContactSettings)):  # fmt: skip
        if not isinstance(value, kind):
            raise ValueError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
    if not 0.5 * contact.foot_length > params.u_max:
        raise ValueError(
            f"contact.foot_length must be > 2 u_max = {2 * params.u_max} m (the CoP must stay on the sole), "
            f"got {contact.foot_length}"
        )
    plant, scene_graph = add_plant(builder, params, contact)
    slider = plant.AddRigidBody("body_slider", SpatialInertia.Zero())
    body = plant.AddRigidBody("body", SpatialInertia(params.m1, np.zeros(3), UnitInertia(0.0, 0.0, 0.0)))
    body_x = plant.AddJoint(PrismaticJoint("body_x", plant.world_frame(), slider.body_frame(), [1.0, 0.0, 0.0]))
    body_z = plant.AddJoint(PrismaticJoint("body_z", slider.body_frame(), body.body_frame(), [0.0, 0.0, 1.0]))
    plant.RegisterVisualGeometry(body, RigidTransform(), Sphere(0.06), "body_visual", [0.8, 0.3, 0.2, 1.0])
    feet, joints = [], []
    for name, y in zip(FOOT_NAMES, FOOT_PLANES, strict=True):
        foot = plant.AddRigidBody(name, SpatialInertia.SolidBoxWithMass(params.m2, contact.foot_length, 0.1, 0.02))
        world_plane = sagittal_frame(plant, f"{name}_plane", plant.world_frame(), y)
        foot_plane = sagittal_frame(plant, f"{name}_frame", foot.body_frame())
        joints.append(plant.AddJoint(PlanarJoint(f"{name}_planar", world_plane, foot_plane)))
        add_sole(plant, foot, contact)
        feet.append(foot)
    ground = add_ground(plant, terrain, contact)
    plant.Finalize()
    nq = plant.num_positions()
    foot_indices = tuple(
        FootIndices(j.position_start(), j.position_start() + 1, j.position_start() + 2,
                    nq + j.velocity_start(), nq + j.velocity_start() + 1, nq + j.velocity_start() + 2)
        for j in joints
    )  # fmt: skip
    indices = BipedIndices(body_x.position_start(), body_z.position_start(), nq + body_x.velocity_start(),
                           nq + body_z.velocity_start(), foot_indices, nq)  # fmt: skip
    return BipedPlant(plant, scene_graph, params, terrain, contact, body, tuple(feet), indices, ground)


def stance_leg(x, indices: BipedIndices, stance: int) -> LegGeometry:
    """The stance leg's geometry (walker.LegGeometry: the body relative to the stance ankle, in world
    axes) from a plant state vector `x` = [q, v] (pure: no Context access)."""
    f = indices.feet[stance]
    return LegGeometry(
        x[f.x], x[f.z], -x[f.pitch], x[indices.body_x] - x[f.x], x[indices.body_z] - x[f.z],
        x[f.x_dot], x[f.z_dot], -x[f.pitch_dot], x[indices.body_x_dot] - x[f.x_dot],
        x[indices.body_z_dot] - x[f.z_dot],
    )  # fmt: skip


def lipm_states(x: np.ndarray, indices: BipedIndices, stance: np.ndarray) -> np.ndarray:
    """(x_c, x_c_dot, x_f, x_f_dot) of a log of plant states (nx x N), the stance foot of column k
    being stance[k] (0 or 1) [4 x N]."""
    stance = np.asarray(stance, dtype=int).reshape(-1)
    pick = [np.where(stance == 0, x[getattr(indices.feet[0], n)], x[getattr(indices.feet[1], n)])
            for n in ("x", "x_dot")]  # fmt: skip
    return np.vstack([x[indices.body_x], x[indices.body_x_dot], pick[0], pick[1]])


def foot_states(x: np.ndarray, indices: BipedIndices, foot: int) -> np.ndarray:
    """One foot's (x, z, pitch about +y, x_dot, z_dot) in a log of plant states (nx x N) [5 x N]."""
    f = indices.feet[foot]
    return np.vstack([x[f.x], x[f.z], -x[f.pitch], x[f.x_dot], x[f.z_dot]])


def standing_penetration(biped: BipedPlant) -> float:
    """How far a sole sinks into the ground under the whole weight (m1 + m2) g [m] (two contacts of
    stiffness point_stiffness in parallel)."""
    p = biped.params
    return (p.m1 + p.m2) * p.g / (2.0 * biped.contact.point_stiffness)


def set_biped_state(
    biped: BipedPlant,
    context,
    x: WalkerState,
    *,
    stance: int = 0,
    swing: tuple[float, float] = (0.0, 0.0),
    swing_velocity: tuple[float, float] = (0.0, 0.0),
) -> None:
    """Put the biped in `context` (the plant's) at the LIPM state `x` on the foot `stance`: that foot
    flat in its equilibrium penetration, the body z_c above its ankle moving horizontally; the other
    foot flat with its ankle at `swing` (x, z) [m], moving at `swing_velocity` [m/s] (z = 0: on the
    ground, unloaded)."""
    if stance not in (0, 1):
        raise ValueError(f"stance must be 0 or 1, got {stance!r}")
    x = WalkerState(*(require_finite(n, v) for n, v in zip(WalkerState._fields, x, strict=True)))
    swing = tuple(require_finite(f"swing[{i}]", v) for i, v in enumerate(swing))
    swing_velocity = tuple(require_finite(f"swing_velocity[{i}]", v) for i, v in enumerate(swing_velocity))
    i = biped.indices
    state = np.zeros(biped.plant.num_multibody_states())
    s, w = i.feet[stance], i.feet[1 - stance]
    z_f = -standing_penetration(biped)
    state[s.x], state[s.z], state[s.x_dot] = x.x_f, z_f, x.x_f_dot
    state[i.body_x], state[i.body_z], state[i.body_x_dot] = x.x_c, z_f + biped.params.z_c, x.x_c_dot
    state[w.x], state[w.z] = swing
    state[w.x_dot], state[w.z_dot] = swing_velocity
    if swing[1] <= 0.0:  # resting unloaded: its own weight's penetration
        state[w.z] = swing[1] - biped.params.m2 * biped.params.g / (2.0 * biped.contact.point_stiffness)
    biped.plant.SetPositionsAndVelocities(context, state)
