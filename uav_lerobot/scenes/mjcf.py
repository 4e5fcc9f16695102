"""MJCF builder: a floor plan plus the drone as one MuJoCo model, compiled once per plan.

:func:`build_mjcf` writes a clean, commented MJCF document in the spirit of MuJoCo Menagerie:
one ``<default>`` class per semantic class, a static world made of the boxes of
:func:`~uav_lerobot.scenes.geometry.scene_boxes` (geoms named after ``Box.name``), and the drone,
a free body whose single collision hull (a box filling the 0.55 x 0.55 x 0.10 m Iris envelope,
or the cylinder inscribed in it: :data:`~uav_lerobot.sim.spec.HULLS`) is the only part that
collides, with visual-only arms and rotors, four rotor sites driven by thrust actuators and a
camera site.

Collision filtering: scene geoms have ``contype=1 conaffinity=0`` and the drone hull
``contype=0 conaffinity=1``, so drone-vs-world pairs collide and world-vs-world pairs are never
computed. Scene geoms sit in geom group 0 (the only group the ray camera sees), the drone hull in
group 3 and its visual parts in group 2.

:func:`compile_scene` caches the compiled :class:`CompiledScene` per plan (building the XML and
compiling costs a few milliseconds); resets reuse the model and only touch ``MjData``.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections import OrderedDict
from dataclasses import dataclass

import mujoco
import numpy as np

from uav_lerobot.scenes.geometry import scene_boxes
from uav_lerobot.scenes.schema import FloorPlan
from uav_lerobot.scenes.semantics import SEMANTIC_COLORS, SemanticClass
from uav_lerobot.sim.spec import DEFAULT_CLOCK, DEFAULT_DRONE, DroneSpec, SimClock

#: Name of the drone's body and of its free joint.
DRONE_BODY = "drone"
#: Rotor sites (and their thrust actuators) in allocation order: front-right, back-left,
#: front-left, back-right (PX4 quad-X numbering).
ROTOR_NAMES = ("rotor_fr", "rotor_bl", "rotor_fl", "rotor_br")
#: Spin direction of each rotor seen from above (+1 counter-clockwise, -1 clockwise).
ROTOR_SPIN = (1, 1, -1, -1)
#: Geom group of the static scene (the ray camera casts against this group only).
SCENE_GROUP = 0
#: Principal inertia of the 3DR Iris (kg m^2), from the PX4 SITL Iris model.
IRIS_INERTIA = (0.029125, 0.029125, 0.055225)
#: Rotor yaw-moment coefficient (m): moment = coefficient x thrust (PX4 / RotorS Iris value).
YAW_MOMENT_COEFF = 0.06
#: Largest thrust of one rotor (N); four give a thrust-to-weight ratio of about 1.9.
MAX_ROTOR_THRUST = 6.0
#: Rotor (propeller disc) radius used for the visual geoms (m).
ROTOR_RADIUS = 0.11

_CLASS_ORDER = (
    SemanticClass.WALL,
    SemanticClass.DOOR,
    SemanticClass.FLOOR,
    SemanticClass.CEILING,
    SemanticClass.UNLABELED,
)
_CACHE_SIZE = 32


def _f(*values: float) -> str:
    """Format numbers compactly for XML attributes."""
    return " ".join(f"{v:.9g}" for v in values)


def _rgba(cls: SemanticClass) -> str:
    r, g, b = SEMANTIC_COLORS[cls]
    return f"{r / 255:.3g} {g / 255:.3g} {b / 255:.3g} 1"


def rotor_positions(drone: DroneSpec) -> list[tuple[float, float]]:
    """Rotor centres ``(x, y)`` in the body frame, in :data:`ROTOR_NAMES` order (X layout)."""
    a = drone.arm_length / math.sqrt(2)
    return [(a, -a), (-a, a), (a, a), (-a, -a)]


def _drone_xml(drone: DroneSpec) -> list[str]:
    hz = drone.half_size[2]
    rotors = rotor_positions(drone)
    arm_len = drone.arm_length
    lines = [
        f"    <!-- The drone: a free body at flight height. Its hull ({drone.hull}) is the only",
        f"         collision geom, bounded by the {_f(*drone.size)} m envelope; arms and rotors",
        "         are visual only. The inertial is the Iris's, the thesis's mass. -->",
        f'    <body name="{DRONE_BODY}" pos="0 0 {drone.flight_height:.6g}">',
        f'      <freejoint name="{DRONE_BODY}"/>',
        f'      <inertial pos="0 0 0" mass="{drone.mass:.6g}" diaginertia="{_f(*IRIS_INERTIA)}"/>',
        _hull_xml(drone),
        '      <geom name="drone_core" class="drone_visual" type="box" size="0.09 0.06 0.035"/>',
    ]
    for k, yaw in enumerate((math.pi / 4, -math.pi / 4)):
        lines.append(
            f'      <geom name="drone_arm_{k}" class="drone_visual" type="box" '
            f'size="{_f(arm_len, 0.012, 0.01)}" euler="0 0 {yaw:.6g}"/>'
        )
    for name, (x, y) in zip(ROTOR_NAMES, rotors, strict=True):
        lines.append(
            f'      <geom name="{name}_disc" class="drone_visual" type="cylinder" '
            f'size="{_f(ROTOR_RADIUS, 0.005)}" pos="{_f(x, y, hz - 0.01)}"/>'
        )
    lines.append("      <!-- Rotor sites: thrust acts along each site's +z. -->")
    for name, (x, y) in zip(ROTOR_NAMES, rotors, strict=True):
        lines.append(f'      <site name="{name}" class="rotor" pos="{_f(x, y, hz - 0.01)}"/>')
    lines += [
        "      <!-- Camera site: optical centre at the body centre (the ray camera casts from the",
        "           pose), looking along the body +x axis (MuJoCo cameras look along -z). -->",
        '      <site name="camera" pos="0 0 0" xyaxes="0 -1 0 0 0 1" size="0.02"/>',
        "    </body>",
    ]
    return lines


def _hull_xml(drone: DroneSpec) -> str:
    hx, hy, hz = drone.half_size
    if drone.hull == "cylinder":
        shape = f'type="cylinder" size="{_f(hx, hz)}"'
    else:
        shape = f'type="box" size="{_f(hx, hy, hz)}"'
    return f'      <geom name="drone_hull" class="drone_hull" {shape}/>'


def build_mjcf(
    plan: FloorPlan, drone: DroneSpec = DEFAULT_DRONE, clock: SimClock = DEFAULT_CLOCK
) -> str:
    """The MJCF document (XML text) of ``plan``'s static scene plus the drone.

    Scene geoms are named after :attr:`~uav_lerobot.scenes.geometry.Box.name` and carry the
    default class of their semantic class (``wall``, ``door``, ``floor``, ``ceiling``,
    ``unlabeled``). The drone starts at the origin at flight height; worlds place it on reset.
    """
    b = plan.bounds
    cx, cy = b.center
    extent = max(b.width, b.height, plan.ceiling_height)
    out = [
        f'<mujoco model="uav_lerobot_{plan.name}">',
        f"  <!-- Floor plan '{plan.name}' ({plan.split}) with a 3DR Iris-sized quadrotor.",
        "       Generated by uav_lerobot.scenes.mjcf.build_mjcf: edit the floor plan. -->",
        '  <compiler angle="radian" autolimits="true"/>',
        f"  <!-- {1 / clock.physics_dt:g} Hz physics; the policy acts every {clock.substeps}"
        " steps. Semi-implicit Euler: nothing here is velocity-dependent (no joint damping,",
        "       no velocity actuators), so implicitfast would give the same result, slower. -->",
        f'  <option timestep="{clock.physics_dt:.6g}" integrator="Euler" gravity="0 0 -9.81"/>',
        f'  <statistic center="{_f(cx, cy, plan.ceiling_height / 2)}" extent="{extent:.6g}"/>',
        "  <visual>",
        '    <headlight ambient="0.5 0.5 0.5" diffuse="0.4 0.4 0.4"/>',
        '    <global offwidth="640" offheight="480"/>',
        "  </visual>",
        "",
        "  <default>",
        "    <!-- Static scene: collides with the drone only (contype 1, conaffinity 0). -->",
        '    <default class="scene">',
        f'      <geom type="box" group="{SCENE_GROUP}" contype="1" conaffinity="0" margin="0"/>',
    ]
    for cls in _CLASS_ORDER:
        name = cls.name.lower()
        out.append(f'      <default class="{name}"><geom rgba="{_rgba(cls)}"/></default>')
    out += [
        "    </default>",
        "    <!-- Drone: the hull collides with the scene (contype 0, conaffinity 1). -->",
        '    <default class="drone">',
        '      <default class="drone_hull">',
        '        <geom group="3" contype="0" conaffinity="1" margin="0" rgba="0.2 0.2 0.25 0.15"/>',
        "      </default>",
        '      <default class="drone_visual">',
        '        <geom group="2" contype="0" conaffinity="0" mass="0" rgba="0.15 0.15 0.18 1"/>',
        "      </default>",
        '      <default class="rotor"><site type="sphere" size="0.015" rgba="1 0.3 0.2 1"/>'
        "</default>",
        "    </default>",
        "  </default>",
        "",
        "  <worldbody>",
        f'    <light name="sun" pos="{_f(cx, cy, plan.ceiling_height + 5)}" dir="0 0 -1" '
        'directional="true"/>',
        "    <!-- Static scene: floor, ceiling, walls, door frames, partitions, furniture. -->",
    ]
    for box in scene_boxes(plan):
        euler = f' euler="0 0 {box.yaw:.9g}"' if box.yaw else ""
        out.append(
            f'    <geom name="{box.name}" class="{box.semantic.name.lower()}" '
            f'pos="{_f(*box.center)}" size="{_f(*box.half)}"{euler}/>'
        )
    out.append("")
    out += _drone_xml(drone)
    out += [
        "  </worldbody>",
        "",
        "  <!-- One thrust actuator per rotor: force f along the site's z plus the reaction",
        f"       yaw moment -spin * {YAW_MOMENT_COEFF:g} m * f (thesis eq. 2.5 allocation). -->",
        "  <actuator>",
    ]
    for name, spin in zip(ROTOR_NAMES, ROTOR_SPIN, strict=True):
        out.append(
            f'    <motor name="{name}" site="{name}" gear="0 0 1 0 0 {-spin * YAW_MOMENT_COEFF:g}" '
            f'ctrlrange="0 {MAX_ROTOR_THRUST:g}"/>'
        )
    out += ["  </actuator>", "</mujoco>", ""]
    return "\n".join(out)


@dataclass(frozen=True, eq=False)
class CompiledScene:
    """A compiled floor plan: the model plus per-geom lookups (shared, treat as read-only)."""

    plan: FloorPlan
    model: mujoco.MjModel
    #: Semantic class id per geom id (int8); -1 for the drone's geoms.
    geom_semantic: np.ndarray
    drone_body_id: int
    #: Geom ids of the drone (hull and visual parts).
    drone_geom_ids: tuple[int, ...]


def plan_key(plan: FloorPlan) -> tuple[str, str]:
    """Cache key of ``plan``: its name and a SHA-1 of its canonical :meth:`FloorPlan.to_dict`."""
    blob = json.dumps(plan.to_dict(), sort_keys=True, separators=(",", ":"))
    return (plan.name, hashlib.sha1(blob.encode()).hexdigest())


def _compile(plan: FloorPlan, drone: DroneSpec) -> CompiledScene:
    model = mujoco.MjModel.from_xml_string(build_mjcf(plan, drone))
    drone_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, DRONE_BODY)
    semantic = np.full(model.ngeom, -1, dtype=np.int8)
    for box in scene_boxes(plan):
        semantic[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, box.name)] = int(box.semantic)
    semantic.flags.writeable = False
    drone_geoms = tuple(int(g) for g in np.flatnonzero(model.geom_bodyid == drone_id))
    return CompiledScene(plan, model, semantic, drone_id, drone_geoms)


_cache: OrderedDict[tuple[tuple[str, str], DroneSpec], CompiledScene] = OrderedDict()


def compile_scene(plan: FloorPlan, drone: DroneSpec = DEFAULT_DRONE) -> CompiledScene:
    """The compiled scene of ``plan`` with ``drone`` and the default clock, cached per plan and
    drone.

    The cache key is :func:`plan_key` and the drone; the same pair returns the same object (the
    last 32 are kept). Worlds share the model and each owns its ``MjData``.
    """
    key = (plan_key(plan), drone)
    scene = _cache.get(key)
    if scene is None:
        scene = _compile(plan, drone)
        _cache[key] = scene
        if len(_cache) > _CACHE_SIZE:
            _cache.popitem(last=False)
    else:
        _cache.move_to_end(key)
    return scene
