"""The planar two-mass walker as a Drake MultibodyPlant: a foot that slips under Drake's contact model.

Bodies and joints (all motion in the world x-z plane, x forward, z up):

- ``foot`` (mass m2): a flat sole of length `ContactSettings.foot_length` on a `PlanarJoint`
  to the world (x, z and pitch). Its frame origin is the ankle, at the sole's level; its centre
  of mass is at the ankle, so its weight has no moment there. Contact geometry: two small spheres,
  heel and toe, whose lowest points lie at the ankle's height.
- ``body`` (mass m1): a point mass on the leg, two prismatic joints in the foot's frame from
  the ankle to the body, ``leg_x`` (along the sole, through a massless ``slider``) and ``leg_z``
  (up the foot).

Actuators, in the order of the plant's actuation input: ``leg_x`` and ``leg_z``, the force of
the leg on the body along the foot's x and z axes [N]. For a point-mass body on a massless leg
this is exactly a revolute ankle plus a telescopic leg: the body feels a pure force F at its
centre (it has no rotational inertia, so no moment can act on it); its reaction on the foot,
-F along the same line, equals -F at the ankle plus the torque -(r x F) = -tau_joint, where
tau_joint = z F_x - delta F_z is the ankle torque on the leg (about +y) and F . e_leg the leg
force (`LegGeometry.ankle_torque_and_leg_force`). The Cartesian joints are chosen over a
revolute ankle and a prismatic leg (polar coordinates) because they have no Coriolis or
centripetal terms, which a discrete plant evaluates with the velocities at the start of its
step: in polar coordinates that made the error of a sticking stance's CoM first order in the time
step (0.13 mm after 0.6 s at 1 ms, against 0.04 mm here) and put three cases of the 200-case
standing sweep of `crosscheck` outside its 5 ms onset tolerance (one here). With the body's
height held at z_c and tau_joint = u_r (m1 + m2) g, x_c'' = omega_n^2 (delta + r1 u_r) in every
contact mode (docs/model.md section 1, whose tau, the torque *on the foot*, is -tau_joint =
-u_r F_z): the horizontal motion is the LIPM's, and the friction cone is |F_x| <= mu (m1 + m2) g.
See `height_and_ankle.HeightAndAnkleController`.

Ground: one box per friction zone of the `Terrain` (`Terrain.zones()`), tops at z = 0, each with
its own CoulombFriction. Drake combines the two geometries' coefficients of a contact pair as
mu = 2 mu_a mu_b / (mu_a + mu_b) (CoulombFriction, CalcContactFrictionFromSurfaceProperties),
so the sole gets `sole_friction` and each zone the coefficient that makes the *pair's* value
the Terrain's (`zone_friction`). Static and kinetic coefficients are equal, as in the LIPM (a
discrete plant would ignore the kinetic one anyway, as Drake's inclined_plane_with_body example
notes). A sole sphere of radius r sunk by d touches both boxes within sqrt(r^2 - (r - d)^2) of a
patch edge (1.8 mm standing: three contact pairs, one with a slanted normal; docs/drake.md §9);
stage one (standing on uniform ground) never meets an edge, stage two's walks do.

Contact model: a *discrete* MultibodyPlant (time step `ContactSettings.time_step`, 1 ms by default,
the controllers' period), point contact, the "lagged" convex approximation of compliant
Hunt & Crossley contact with regularized friction that the SAP solver solves (Drake's default
and recommended approximation when no strong impacts must be resolved: stage one has none). The
"similar" and "sap" approximations glide, O(time_step), while sliding: on the 185 mm slide of the
standing sweep's case (mu, u_r) = (0.221, -0.028) they slid 16 % and 24 % too far at 1 ms, "lagged"
0.5 %.
Why discrete: a continuous plant would have to integrate the stiff contact and the Stribeck
friction with an error-controlled integrator taking micro-steps, calling the Python controllers
at every derivative evaluation; the discrete plant evaluates them once per step and is
unconditionally stable. The cost is an O(time_step) resolution of event times.

The plant's output ports are live, not sampled (`use_sampled_output_ports=False`): with sampled
ports the step at a control tick used the actuation from before that tick's unrestricted updates,
so a CoP offset sampled at a tick acted one step late (measured: that alone made a 185 mm slide
5 % short at a 1 ms step).

The discrete plant advances by symplectic Euler, v+ = v + h a(q), q+ = q + h v+: its positions
are those of the leapfrog scheme, second-order accurate if the velocities are read as half-step
velocities, v_k = v(t_k - h/2). `start_leapfrog` sets the initial velocities that way (from one
trial step of the whole diagram) and `leapfrog_velocities` reads a log back at the step times.

Friction is regularized with the stiction tolerance v_s = `ContactSettings.stiction_tolerance`:
the friction force is mu N f(|v|/v_s) with f(s) = s / sqrt(1 + s^2). A foot under a horizontal load
phi mu N (phi < 1) therefore creeps at v_s phi / sqrt(1 - phi^2): 0 at zero load, below v_s
up to phi = 0.71, and it slides once the load reaches mu N (at |v| = 10 v_s the friction is 99.5 %
of mu N). `SLIDING_SPEED_FACTOR` * v_s is the sliding speed the results call slipping.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from pydrake.geometry import AddContactMaterial, Box, ProximityProperties, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    PlanarJoint,
    PrismaticJoint,
    SpatialInertia,
    UnitInertia,
)

from drake_slip.hybrid import WalkerState
from drake_slip.params import Terrain, WalkerParams
from drake_slip.validation import require_finite, require_nonnegative, require_positive

APPROXIMATIONS = ("lagged", "similar", "sap")  # SAP-solved discrete approximations (TAMSI is deprecated)
SLIDING_SPEED_FACTOR = 10.0  # a foot slides when |x_f_dot| > this * v_s: friction >= 99.5 % of mu N
GROUND_MARGIN = 50.0  # [m] the ground boxes reach this far beyond the outermost patch edge (or 0)
GROUND_THICKNESS = 1.0  # [m]
GROUND_WIDTH = 1.0  # [m] across the sagittal plane
GROUND_VISUAL_HEIGHT = 0.06  # [m] the ground's visual: a slab at the top of its collision box
SOLE_VISUAL_HEIGHT = 0.02  # [m] the foot's visual: a box on the sole


@dataclass(frozen=True, kw_only=True)
class ContactSettings:
    """Drake's contact model and the foot's geometry; units in brackets."""

    time_step: float = 1e-3  # discrete plant period [s], > 0 (the controllers' period)
    approximation: str = "lagged"  # discrete contact approximation: "lagged", "similar" or "sap"
    stiction_tolerance: float = 1e-4  # v_s, friction regularization [m/s], > 0 (lagged/similar only)
    point_stiffness: float = 1e6  # stiffness of one sole contact against the ground [N/m], > 0
    dissipation: float = 10.0  # Hunt & Crossley dissipation [s/m], >= 0
    foot_length: float = 0.2  # heel to toe [m], > 2 u_max: the CoP must stay on the sole
    sole_radius: float = 0.005  # radius of the heel and toe contact spheres [m], > 0
    sole_friction: float = 1.0  # the sole's own CoulombFriction [-], > 0 (see zone_friction)

    def __post_init__(self):
        for name in ("time_step", "stiction_tolerance", "point_stiffness", "foot_length", "sole_radius",
                     "sole_friction"):  # fmt: skip
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))
        object.__setattr__(self, "dissipation", require_nonnegative("dissipation", self.dissipation))
        if self.approximation not in APPROXIMATIONS:
            raise ValueError(f"approximation must be one of {', '.join(APPROXIMATIONS)}, got {self.approximation!r}")

    @property
    def sliding_speed(self) -> float:
        """The foot speed above which the results call the foot sliding [m/s]."""
        return SLIDING_SPEED_FACTOR * self.stiction_tolerance


def zone_friction(mu: float, sole: float) -> float:
    """The ground coefficient that makes Drake's combination 2 mu_a mu_b/(mu_a + mu_b) of the
    sole's `sole` and the ground's equal `mu` [-]; needs mu < 2 sole."""
    mu = require_nonnegative("mu", mu)
    sole = require_positive("sole_friction", sole)
    if not mu < 2.0 * sole:
        raise ValueError(f"mu must be < 2 sole_friction = {2.0 * sole} (Drake's friction combination), got {mu}")
    return mu * sole / (2.0 * sole - mu)


class WalkerPlant(NamedTuple):
    """The plant, its SceneGraph and what the other systems of the walker need to know about it."""

    plant: object  # MultibodyPlant
    scene_graph: object  # SceneGraph
    params: WalkerParams
    terrain: Terrain
    contact: ContactSettings
    foot: object  # RigidBody
    body: object  # RigidBody
    foot_joint: object  # PlanarJoint
    leg_x: object  # PrismaticJoint, along the sole
    leg_z: object  # PrismaticJoint, up the foot
    ground: tuple  # GeometryId per friction zone, in Terrain.zones() order


def add_walker_plant(
    builder, *, params: WalkerParams, terrain: Terrain, contact: ContactSettings | None = None
) -> WalkerPlant:
    """Add the walker's MultibodyPlant and SceneGraph to `builder` (finalized)."""
    contact = contact if contact is not None else ContactSettings()
    for name, value, kind in (("params", params, WalkerParams), ("terrain", terrain, Terrain),
                              ("contact", contact, ContactSettings)):  # fmt: skip
        if not isinstance(value, kind):
            raise ValueError(f"{name} must be a {kind.__name__}, got {type(value).__name__}")
    half = 0.5 * contact.foot_length
    if not half > params.u_max:
        raise ValueError(
            f"contact.foot_length must be > 2 u_max = {2 * params.u_max} m (the CoP must stay on the sole), "
            f"got {contact.foot_length}"
        )
    plant, scene_graph = add_plant(builder, params, contact)

    foot = plant.AddRigidBody("foot", SpatialInertia.SolidBoxWithMass(params.m2, contact.foot_length, 0.1, 0.02))
    slider = plant.AddRigidBody("slider", SpatialInertia.Zero())
    body = plant.AddRigidBody("body", SpatialInertia(params.m1, np.zeros(3), UnitInertia(0.0, 0.0, 0.0)))

    world_plane = sagittal_frame(plant, "sagittal_plane", plant.world_frame())
    foot_plane = sagittal_frame(plant, "foot_plane", foot.body_frame())
    foot_joint = plant.AddJoint(PlanarJoint("foot_planar", world_plane, foot_plane))
    leg_x = plant.AddJoint(PrismaticJoint("leg_x", foot.body_frame(), slider.body_frame(), [1.0, 0.0, 0.0]))
    leg_z = plant.AddJoint(PrismaticJoint("leg_z", slider.body_frame(), body.body_frame(), [0.0, 0.0, 1.0]))
    plant.AddJointActuator("leg_x", leg_x)
    plant.AddJointActuator("leg_z", leg_z)

    add_sole(plant, foot, contact)
    plant.RegisterVisualGeometry(body, RigidTransform(), Sphere(0.06), "body_visual", [0.8, 0.3, 0.2, 1.0])
    ground = add_ground(plant, terrain, contact)
    plant.Finalize()
    return WalkerPlant(plant, scene_graph, params, terrain, contact, foot, body, foot_joint, leg_x, leg_z, ground)


def add_plant(builder, params: WalkerParams, contact: ContactSettings):
    """A discrete MultibodyPlant named "multibody_plant" (with its SceneGraph) in `builder`, with the
    contact model of `contact` (see the module docstring) and gravity params.g; not finalized."""
    config = MultibodyPlantConfig(
        time_step=contact.time_step,
        contact_model="point",
        discrete_contact_approximation=contact.approximation,
        stiction_tolerance=contact.stiction_tolerance,
        use_sampled_output_ports=False,
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    plant.set_name("multibody_plant")
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -params.g])
    return plant, scene_graph


def sagittal_frame(plant, name: str, parent, y: float = 0.0):
    """A frame on `parent` at `y` [m] across the plane whose x-y plane is the world's x-z plane
    (frame y = world z; its z axis, a PlanarJoint's rotation axis, is world -y): the plane a
    PlanarJoint moves in."""
    to_sagittal = RigidTransform(RotationMatrix.MakeXRotation(math.pi / 2), [0.0, y, 0.0])
    return plant.AddFrame(FixedOffsetFrame(name, parent, to_sagittal))


def add_sole(plant, foot, contact: ContactSettings) -> None:
    """Register the foot's sole on `plant`: the heel and toe contact spheres, their lowest points at
    the foot frame's origin height (the ankle), `contact.foot_length` apart, and a flat visual sole."""
    half = 0.5 * contact.foot_length
    sole = CoulombFriction(contact.sole_friction, contact.sole_friction)
    for name, x in (("heel", -half), ("toe", half)):
        props = ProximityProperties()
        AddContactMaterial(properties=props, dissipation=contact.dissipation,
                           point_stiffness=2.0 * contact.point_stiffness, friction=sole)  # fmt: skip
        where = RigidTransform([x, 0.0, contact.sole_radius])  # lowest point at the ankle's height
        plant.RegisterCollisionGeometry(foot, where, Sphere(contact.sole_radius), name, props)
        plant.RegisterVisualGeometry(foot, where, Sphere(contact.sole_radius), f"{name}_visual", [0.2, 0.2, 0.2, 1.0])
    plant.RegisterVisualGeometry(foot, RigidTransform([0.0, 0.0, 0.5 * SOLE_VISUAL_HEIGHT]),
                                 Box(contact.foot_length, 0.06, SOLE_VISUAL_HEIGHT), "sole_visual",
                                 [0.2, 0.2, 0.2, 1.0])  # fmt: skip


def add_ground(plant, terrain: Terrain, contact: ContactSettings) -> tuple:
    """Register one ground box per friction zone of `terrain` on the world body of `plant` (tops at
    z = 0, `zone_friction` so the pair's coefficient is the zone's); their GeometryIds in order."""
    ground = []
    for i, (x0, x1, mu) in enumerate(_finite_zones(terrain)):
        props = ProximityProperties()
        mu_ground = zone_friction(mu, contact.sole_friction)
        # Stiffnesses combine in series, dissipations weighted by them: two equal halves give the
        # pair exactly point_stiffness and dissipation.
        AddContactMaterial(properties=props, dissipation=contact.dissipation,
                           point_stiffness=2.0 * contact.point_stiffness,
                           friction=CoulombFriction(mu_ground, mu_ground))  # fmt: skip
        box = Box(x1 - x0, GROUND_WIDTH, GROUND_THICKNESS)
        where = RigidTransform([0.5 * (x0 + x1), 0.0, -0.5 * GROUND_THICKNESS])
        ground.append(plant.RegisterCollisionGeometry(plant.world_body(), where, box, f"ground_{i}", props))
        shade = min(mu / 0.8, 1.0)  # darker blue where more slippery, as systems.visualizer draws it
        rgba = [0.55 * shade + 0.15, 0.55 * shade + 0.35, 0.6 * shade + 0.4 * (1 - shade) + 0.2, 1.0]
        slab = RigidTransform([0.5 * (x0 + x1), 0.0, -0.5 * GROUND_VISUAL_HEIGHT])  # a thin top: not the 1 m box
        plant.RegisterVisualGeometry(plant.world_body(), slab, Box(x1 - x0, 0.2, GROUND_VISUAL_HEIGHT),
                                     f"ground_{i}_visual", rgba)  # fmt: skip
    return tuple(ground)


def _finite_zones(terrain: Terrain):
    """Terrain.zones() with the two infinite ends cut GROUND_MARGIN beyond the outermost edges."""
    edges = terrain.edges
    lo = (edges.min() if edges.size else 0.0) - GROUND_MARGIN
    hi = (edges.max() if edges.size else 0.0) + GROUND_MARGIN
    return [(max(x0, lo), min(x1, hi), mu) for x0, x1, mu in terrain.zones()]


class Coordinates(NamedTuple):
    """Where the walker's generalized coordinates sit in the plant's state vector [q, v]."""

    x_f: int  # foot (ankle) x [m]
    z_f: int  # foot (ankle) z [m]
    pitch: int  # planar joint angle [rad]: about world -y, so the foot's pitch about +y is -pitch
    leg_x: int  # body from the ankle along the sole [m]
    leg_z: int  # body from the ankle up the foot [m]
    nq: int  # number of positions (the velocities follow)


def coordinates(walker: WalkerPlant) -> Coordinates:
    """The state-vector indices of `walker`'s coordinates."""
    start = walker.foot_joint.position_start()
    return Coordinates(start, start + 1, start + 2, walker.leg_x.position_start(), walker.leg_z.position_start(),
                       walker.plant.num_positions())  # fmt: skip


class LegGeometry(NamedTuple):
    """The leg in the world, from the plant's state [m, rad, m/s, rad/s]: the body relative to the
    ankle is (delta, height), the foot pitched by `pitch` about +y."""

    x_f: float  # ankle x
    z_f: float  # ankle z
    pitch: float  # foot pitch about +y
    delta: float  # x_c - x_f
    height: float  # body above the ankle
    x_f_dot: float
    z_f_dot: float
    pitch_dot: float
    delta_dot: float
    height_dot: float

    def lipm_state(self) -> WalkerState:
        """(x_c, x_c_dot, x_f, x_f_dot) [m, m/s, m, m/s] of the two-mass LIPM."""
        return WalkerState(self.x_f + self.delta, self.x_f_dot + self.delta_dot, self.x_f, self.x_f_dot)

    def ankle_torque_and_leg_force(self, f_x: float, f_z: float) -> tuple[float, float]:
        """The world force (f_x, f_z) [N] of the leg on the body as a revolute ankle's torque on the
        leg about +y [N m] and a telescopic leg's axial force [N]."""
        length = math.hypot(self.delta, self.height)
        return self.height * f_x - self.delta * f_z, (self.delta * f_x + self.height * f_z) / length

    def to_foot(self, f_x: float, f_z: float) -> tuple[float, float]:
        """A world vector (f_x, f_z) in the foot's axes (the leg joints' generalized forces)."""
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        return c * f_x - s * f_z, s * f_x + c * f_z


def leg_geometry(x, c: Coordinates) -> LegGeometry:
    """The leg's geometry from a plant state vector `x` = [q, v] (pure: no Context access)."""
    n = c.nq
    b, b_dot = -x[c.pitch], -x[n + c.pitch]  # pitch about +y
    r_x, r_z, r_x_dot, r_z_dot = x[c.leg_x], x[c.leg_z], x[n + c.leg_x], x[n + c.leg_z]
    cb, sb = math.cos(b), math.sin(b)
    delta, height = cb * r_x + sb * r_z, cb * r_z - sb * r_x  # R_y(b) (r_x, r_z)
    delta_dot = cb * r_x_dot + sb * r_z_dot + b_dot * height
    height_dot = cb * r_z_dot - sb * r_x_dot - b_dot * delta
    return LegGeometry(x[c.x_f], x[c.z_f], b, delta, height, x[n + c.x_f], x[n + c.z_f], b_dot, delta_dot,
                       height_dot)  # fmt: skip


def lipm_states(x: np.ndarray, c: Coordinates) -> np.ndarray:
    """`leg_geometry(...).lipm_state()` of every column of a log of plant states (nx x N) [4 x N]."""
    n = c.nq
    b, b_dot = -x[c.pitch], -x[n + c.pitch]
    r_x, r_z, r_x_dot, r_z_dot = x[c.leg_x], x[c.leg_z], x[n + c.leg_x], x[n + c.leg_z]
    cb, sb = np.cos(b), np.sin(b)
    delta, height = cb * r_x + sb * r_z, cb * r_z - sb * r_x
    delta_dot = cb * r_x_dot + sb * r_z_dot + b_dot * height
    return np.vstack([x[c.x_f] + delta, x[n + c.x_f] + delta_dot, x[c.x_f], x[n + c.x_f]])


def body_heights(x: np.ndarray, c: Coordinates) -> np.ndarray:
    """The body's height above the ankle [m] in every column of a log of plant states (1 x N)."""
    b = -x[c.pitch]
    return (np.cos(b) * x[c.leg_z] - np.sin(b) * x[c.leg_x]).reshape(1, -1)


def standing_penetration(walker: WalkerPlant) -> float:
    """How far the sole sinks into the ground under the whole weight (m1 + m2) g [m]: two contacts
    of stiffness point_stiffness in parallel."""
    p = walker.params
    return (p.m1 + p.m2) * p.g / (2.0 * walker.contact.point_stiffness)


def set_lipm_state(walker: WalkerPlant, context, x: WalkerState) -> None:
    """Put the walker in `context` (the plant's) at the LIPM state `x`: foot flat and resting in its
    equilibrium penetration, the body z_c above the ankle, moving horizontally only."""
    values = zip(WalkerState._fields, x, strict=True)
    x = WalkerState(*(require_finite(name, v) for name, v in values))
    c = coordinates(walker)
    q = np.zeros(c.nq)
    v = np.zeros(walker.plant.num_velocities())
    q[c.x_f], q[c.z_f], q[c.leg_x], q[c.leg_z] = x.x_f, -standing_penetration(walker), x.delta, walker.params.z_c
    v[c.x_f], v[c.leg_x] = x.x_f_dot, x.delta_dot
    walker.plant.SetPositionsAndVelocities(context, np.concatenate([q, v]))


def get_lipm_state(walker: WalkerPlant, context) -> WalkerState:
    """The LIPM state (x_c, x_c_dot, x_f, x_f_dot) of the walker in `context` (the plant's)."""
    x = walker.plant.GetPositionsAndVelocities(context)
    return leg_geometry(x, coordinates(walker)).lipm_state()


def start_leapfrog(simulator, walker: WalkerPlant) -> None:
    """Turn the velocities at t = 0 in `simulator`'s context into the leapfrog's v(-h/2) = v(0) - a(0) h/2,
    with a(0) from one trial step of the whole diagram on a copy of the context, so the discrete
    plant's positions are second-order accurate (see the module docstring)."""
    from pydrake.systems.analysis import Simulator

    root = simulator.get_mutable_context()
    plant = walker.plant
    context = plant.GetMyMutableContextFromRoot(root)
    trial = Simulator(simulator.get_system(), root.Clone())
    trial.AdvanceTo(root.get_time() + walker.contact.time_step)
    v0 = plant.GetVelocities(context)
    v1 = plant.GetVelocities(plant.GetMyContextFromRoot(trial.get_context()))
    plant.SetVelocities(context, 1.5 * v0 - 0.5 * v1)


def leapfrog_velocities(times: np.ndarray, velocities: np.ndarray) -> np.ndarray:
    """Velocities logged at the step times `times` (the plant's v_k = v(t_k - h/2)) as velocities at
    those times: the mean of consecutive samples (the last one kept) [same shape]."""
    v = np.array(velocities, dtype=float, copy=True)
    if v.shape[-1] > 1:
        v[..., :-1] = 0.5 * (v[..., :-1] + v[..., 1:])
    return v
