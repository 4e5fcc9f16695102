"""Drone controllers: turn a normalised action (forward, yaw rate) into 25 physics substeps.

Two controllers share one interface (:class:`Controller`): ``reset`` places the drone level at
flight height, ``step`` advances one policy step and returns whether the drone touched the scene
during any substep.

* :class:`IdealController` (the thesis's): the commanded body velocity is followed exactly. The
  drone is a force-free body (gravity cancelled by an applied force, no damping), so a velocity
  set once stays constant through ``mj_step(nstep=25)`` run in C. The velocity is the chord of the
  unicycle arc, so the end pose is the exact arc end; any contact impulse changes the velocity,
  which is how contacts in any substep are detected. Far from every obstacle the substeps are
  skipped altogether (no contact is geometrically possible; the result is identical).
* :class:`QuadrotorController`: real gravity and four rotor thrusts (thesis eq. 2.5 allocation,
  applied by MuJoCo site actuators), flown by a geometric SE(3) controller (Lee et al., 2010)
  that tracks the forward speed in the heading frame, the yaw rate and a 1.2 m altitude.

See docs/simulator.md for the numbers and the reasoning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from uav_lerobot.scenes.mjcf import (
    MAX_ROTOR_THRUST,
    ROTOR_SPIN,
    YAW_MOMENT_COEFF,
    CompiledScene,
    rotor_positions,
)
from uav_lerobot.sim.spec import DEFAULT_CLOCK, DEFAULT_DRONE, DroneSpec, SimClock

#: The thesis's collision threshold: a contact force of at least 0.01 N.
CONTACT_FORCE_THRESHOLD = 0.01
GRAVITY = 9.81
#: Names accepted by :func:`make_controller`.
CONTROLLERS = ("ideal", "quadrotor")


class Controller(Protocol):
    """What :class:`~uav_lerobot.sim.world.DroneWorld` drives."""

    def reset(self, data: mujoco.MjData, x: float, y: float, yaw: float) -> None:
        """Place the drone level at flight height at ``(x, y)`` facing ``yaw``, at rest."""
        ...

    def step(self, data: mujoco.MjData, forward: float, yaw_rate: float) -> bool:
        """Advance one policy step; return True if the drone touched the scene in any substep."""
        ...


def wrap_angle(a: float) -> float:
    """``a`` wrapped to ``[-pi, pi)``."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def yaw_of_quat(w: float, x: float, y: float, z: float) -> float:
    """Yaw (rotation about world z, ZYX convention) of the unit quaternion ``(w, x, y, z)``."""
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def unicycle_arc(
    x: float, y: float, yaw: float, v: float, w: float, t: float
) -> tuple[float, float, float]:
    """End pose ``(x, y, yaw)`` after ``t`` s at speed ``v`` and yaw rate ``w`` (yaw unwrapped).

    The displacement is the chord of the arc: length ``v t sinc(w t / 2)`` along the mean
    heading ``yaw + w t / 2`` (a straight line when ``w = 0``).
    """
    half = 0.5 * w * t
    sinc = math.sin(half) / half if abs(half) > 1e-9 else 1.0 - half * half / 6.0
    chord = v * t * sinc
    heading = yaw + half
    return (x + chord * math.cos(heading), y + chord * math.sin(heading), yaw + w * t)


def has_penetrating_contact(data: mujoco.MjData) -> bool:
    """Whether the current contact list holds a contact with negative distance (a real touch).

    Only drone-vs-scene pairs can collide in these models; the distance filter keeps this exact
    should a contact margin ever be set.
    """
    return data.ncon > 0 and bool((data.contact.dist[: data.ncon] < 0).any())


def _place_level(data: mujoco.MjData, qadr: int, x: float, y: float, z: float, yaw: float) -> None:
    """Write a level pose (yaw only) into the drone's free-joint ``qpos``."""
    data.qpos[qadr : qadr + 7] = (x, y, z, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))


class _FreeJointDrone:
    """What both controllers share: the scene's model, the drone and clock it was compiled with
    (others are refused), and the drone's free-joint addresses."""

    def __init__(self, scene: CompiledScene, drone: DroneSpec, clock: SimClock) -> None:
        m = scene.model
        body = scene.drone_body_id
        if abs(m.opt.timestep - clock.physics_dt) > 1e-12:
            raise ValueError(
                f"clock.physics_dt={clock.physics_dt} but the model has {m.opt.timestep}"
            )
        if abs(m.body_mass[body] - drone.mass) > 1e-9:
            raise ValueError(
                f"drone.mass={drone.mass} but the model's drone weighs {m.body_mass[body]}"
            )
        self.model = m
        self.drone = drone
        self.clock = clock
        self._qadr = int(m.jnt_qposadr[m.body_jntadr[body]])
        self._vadr = int(m.jnt_dofadr[m.body_jntadr[body]])

    def _place_at_rest(self, data: mujoco.MjData, x: float, y: float, yaw: float) -> None:
        """Place the drone level (yaw only) at flight height, at rest."""
        _place_level(data, self._qadr, x, y, self.drone.flight_height, yaw)
        data.qvel[self._vadr : self._vadr + 6] = 0.0


class IdealController(_FreeJointDrone):
    """The thesis's ideal controller: exact kinematic following of the commanded velocity.

    Per policy step of duration ``T``: ``v = forward * max_forward_speed``,
    ``w = yaw_rate * max_yaw_rate``; the drone moves along the unicycle arc to
    :func:`unicycle_arc` ``(x, y, yaw, v, w, T)`` at exactly flight height, level.

    Contacts: the world-frame velocity of the chord and the yaw rate are written to ``qvel`` once;
    the body is force-free (gravity cancelled by ``qfrc_applied``, no damping), so it moves
    exactly along the chord through ``mj_step(nstep=substeps)`` unless a contact impulse acts.
    Collided means the final linear velocity differs from the commanded one by at least the
    impulse of :data:`CONTACT_FORCE_THRESHOLD` over one substep (7.7e-5 m/s for 1.3 kg), or the
    end pose penetrates the scene. Without contact the pose is snapped to the analytic end pose
    (bit-identical whether or not substeps ran); after a contact the physics position and yaw
    are kept, levelled at flight height.

    When the clearance from the start position to every scene geom that reaches flight height
    exceeds the drone's circumradius plus the step's travel (plus 2 cm), no substep can touch
    anything and the substeps are skipped (``always_simulate=True`` disables this shortcut).
    Either way ``data`` ends with the end pose's kinematics and its (current) contact list.
    """

    def __init__(
        self,
        scene: CompiledScene,
        drone: DroneSpec = DEFAULT_DRONE,
        clock: SimClock = DEFAULT_CLOCK,
        always_simulate: bool = False,
    ) -> None:
        super().__init__(scene, drone, clock)
        m = scene.model
        self.always_simulate = always_simulate
        body = scene.drone_body_id
        self._weight = float(m.body_mass[body]) * -float(m.opt.gravity[2])
        self._dv_threshold = CONTACT_FORCE_THRESHOLD * clock.physics_dt / float(m.body_mass[body])
        self._margin = drone.circumradius + 0.02
        # Last clearance query: the clearance is 1-Lipschitz, so it bounds nearby ones too.
        self._clear_at = (math.inf, math.inf, -math.inf)
        self._init_obstacles()

    def _init_obstacles(self) -> None:
        """Footprints of the static geoms that may touch the drone at flight height.

        Boxes rotated about z only (all the builder makes) keep their exact footprint; any other
        geom is replaced by the square around its bounding sphere (conservative).
        """
        m = self.model
        hz = self.drone.half_size[2]
        z_lo, z_hi = self.drone.flight_height - hz - 0.02, self.drone.flight_height + hz + 0.02
        rows = []
        for g in range(m.ngeom):
            if m.geom_bodyid[g] != 0 or not m.geom_contype[g]:
                continue
            qw, qx, qy, qz = m.geom_quat[g]
            x, y, z = m.geom_pos[g]
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX and qx == 0.0 and qy == 0.0:
                hx, hy, hzg, yaw = *m.geom_size[g], 2 * math.atan2(qz, qw)
            else:
                hx = hy = hzg = float(m.geom_rbound[g])
                yaw = 0.0
            if z - hzg < z_hi and z + hzg > z_lo:
                rows.append((x, y, hx, hy, math.cos(yaw), math.sin(yaw)))
        ox, oy, ohx, ohy, oc, os_ = np.array(rows, dtype=float).reshape(-1, 6).T.copy()
        self._ox, self._oy, self._ohx, self._ohy, self._oc, self._os = ox, oy, ohx, ohy, oc, os_

    def clearance(self, x: float, y: float) -> float:
        """Horizontal distance from ``(x, y)`` to the nearest scene geom at flight height (m)."""
        if self._ox.size == 0:
            return math.inf
        dx, dy = x - self._ox, y - self._oy
        ex = np.maximum(np.abs(dx * self._oc + dy * self._os) - self._ohx, 0.0)
        ey = np.maximum(np.abs(dy * self._oc - dx * self._os) - self._ohy, 0.0)
        return math.sqrt(float(np.min(ex * ex + ey * ey)))

    def _is_clear(self, x: float, y: float, needed: float) -> bool:
        """Whether the clearance at ``(x, y)`` exceeds ``needed``, reusing the last query."""
        cx, cy, clear = self._clear_at
        if clear - math.hypot(x - cx, y - cy) > needed:
            return True
        clear = self.clearance(x, y)
        self._clear_at = (x, y, clear)
        return clear > needed

    def reset(self, data: mujoco.MjData, x: float, y: float, yaw: float) -> None:
        """Place the drone level at flight height, at rest, with gravity cancelled."""
        self._place_at_rest(data, x, y, yaw)
        data.qfrc_applied[self._vadr + 2] = self._weight
        mujoco.mj_forward(self.model, data)

    def step(self, data: mujoco.MjData, forward: float, yaw_rate: float) -> bool:
        """Advance one policy step along the commanded arc; True on any contact."""
        m, qa, va = self.model, self._qadr, self._vadr
        t = self.clock.policy_dt
        v = min(max(forward, 0.0), 1.0) * self.drone.max_forward_speed
        w = min(max(yaw_rate, -1.0), 1.0) * self.drone.max_yaw_rate
        x0, y0, _, qw, qx, qy, qz = data.qpos[qa : qa + 7].tolist()
        yaw0 = yaw_of_quat(qw, qx, qy, qz)
        x1, y1, yaw1 = unicycle_arc(x0, y0, yaw0, v, w, t)
        t0 = data.time
        collided = False
        simulate = self.always_simulate or not self._is_clear(x0, y0, self._margin + v * t)
        if simulate:
            vx, vy = (x1 - x0) / t, (y1 - y0) / t
            data.qvel[va : va + 6] = (vx, vy, 0.0, 0.0, 0.0, w)
            mujoco.mj_step(m, data, nstep=self.clock.substeps)
            ux, uy, uz = data.qvel[va : va + 3].tolist()
            dv = math.sqrt((ux - vx) ** 2 + (uy - vy) ** 2 + uz * uz)
            collided = dv >= self._dv_threshold
        if collided:
            x1, y1, _, qw, qx, qy, qz = data.qpos[qa : qa + 7].tolist()
            yaw1 = yaw_of_quat(qw, qx, qy, qz)
            wz = float(data.qvel[va + 5])
            vx, vy = data.qvel[va : va + 2].tolist()
        else:
            wz = w
            vx, vy = v * math.cos(yaw1), v * math.sin(yaw1)
        _place_level(data, qa, x1, y1, self.drone.flight_height, wrap_angle(yaw1))
        data.qvel[va : va + 6] = (vx, vy, 0.0, 0.0, 0.0, wz)
        data.time = t0 + t
        if not simulate:
            # Clear of every obstacle at both ends: no contacts to recompute, poses suffice.
            mujoco.mj_kinematics(m, data)
            return False
        mujoco.mj_forward(m, data)
        return collided or has_penetrating_contact(data)


def allocation_matrix(
    arm_length: float = DEFAULT_DRONE.arm_length, yaw_coeff: float = YAW_MOMENT_COEFF
) -> np.ndarray:
    """Thesis eq. 2.5 for the X layout: ``[T, Mx, My, Mz] = A @ [f_fr, f_bl, f_fl, f_br]``.

    Rotor ``i`` at body ``(x_i, y_i)`` pushing ``f_i`` along body z gives ``Mx += y_i f_i``,
    ``My -= x_i f_i``; its drag reacts on the body as ``Mz -= spin_i * yaw_coeff * f_i``
    (``spin_i = +1`` for counter-clockwise rotors).
    """
    drone = DroneSpec(arm_length=arm_length)
    pos = rotor_positions(drone)
    return np.array(
        [
            [1.0, 1.0, 1.0, 1.0],
            [y for _, y in pos],
            [-x for x, _ in pos],
            [-s * yaw_coeff for s in ROTOR_SPIN],
        ]
    )


@dataclass(frozen=True)
class QuadrotorGains:
    """Gains of :class:`QuadrotorController` (SI units; attitude gains in N m per rad, rad/s).

    Attitude: natural frequency 16 rad/s, damping 0.9 on roll/pitch (``k_R = J w^2``,
    ``k_W = 2 zeta w J`` with Iris inertia 0.0291 kg m^2); yaw 4 rad/s, damping 1.0
    (J_z = 0.0552). Altitude: 5 rad/s, damping 1 (per unit mass). Horizontal velocity: a 0.2 s
    time constant, the acceleration demand capped at ``g tan(25 deg)`` so the tilt stays < 25 deg.
    """

    k_z: float = 25.0  # 1/s^2
    k_vz: float = 10.0  # 1/s
    k_vxy: float = 5.0  # 1/s
    max_tilt: float = math.radians(25.0)
    k_r_xy: float = 7.456  # N m / rad
    k_w_xy: float = 0.8388  # N m s / rad
    k_r_z: float = 0.8836
    k_w_z: float = 0.4418
    max_yaw_lead: float = 0.5  # rad, anti-windup of the yaw reference

    def gravity_tilt_limit(self, gravity: float) -> float:
        """Largest horizontal acceleration demand (m/s^2): the one that tilts by ``max_tilt``."""
        return gravity * math.tan(self.max_tilt)


class QuadrotorController(_FreeJointDrone):
    """Dynamic quadrotor flown by a geometric SE(3) controller (Lee, Leok, McClamroch 2010).

    Each 10 ms substep reads the state, computes the desired force ``F = m (a_cmd + g e3)`` from
    an altitude PD and a heading-frame velocity P loop (plus the turn's centripetal feed-forward),
    the desired attitude ``R_d`` from ``b3_d = F / |F|`` and the yaw reference, the thrust
    ``T = F . R e3`` and the moment ``M = -k_R e_R - k_W e_W + W x J W``, then inverts
    :func:`allocation_matrix` to four rotor thrusts (clipped to ``[0, MAX_ROTOR_THRUST]``, the
    yaw moment yielding first) written to the rotor actuators, and calls ``mj_step``. Any contact
    at the start of a substep or at the end pose counts as a collision.
    """

    def __init__(
        self,
        scene: CompiledScene,
        drone: DroneSpec = DEFAULT_DRONE,
        clock: SimClock = DEFAULT_CLOCK,
        gains: QuadrotorGains = QuadrotorGains(),  # noqa: B008 - frozen dataclass
    ) -> None:
        super().__init__(scene, drone, clock)
        m = scene.model
        self.gains = gains
        body = scene.drone_body_id
        self._mass = float(m.body_mass[body])
        self._inertia = tuple(float(i) for i in m.body_inertia[body])
        self._gravity = -float(m.opt.gravity[2])
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, i) for i in range(m.nu)]
        self._act = slice(names.index("rotor_fr"), names.index("rotor_fr") + 4)
        self._ainv = np.linalg.inv(allocation_matrix(drone.arm_length, YAW_MOMENT_COEFF)).tolist()
        self._yaw_ref = 0.0

    def reset(self, data: mujoco.MjData, x: float, y: float, yaw: float) -> None:
        """Place the drone level at flight height, at rest, rotors at hover thrust."""
        self._place_at_rest(data, x, y, yaw)
        data.ctrl[self._act] = self._mass * self._gravity / 4
        self._yaw_ref = yaw
        mujoco.mj_forward(self.model, data)

    def step(self, data: mujoco.MjData, forward: float, yaw_rate: float) -> bool:
        """Fly one policy step (``clock.substeps`` controlled substeps); True on any contact."""
        m, g = self.model, self.gains
        v_cmd = min(max(forward, 0.0), 1.0) * self.drone.max_forward_speed
        r_cmd = min(max(yaw_rate, -1.0), 1.0) * self.drone.max_yaw_rate
        dt, z_ref = self.clock.physics_dt, self.drone.flight_height
        mass, grav = self._mass, self._gravity
        jx, jy, jz = self._inertia
        k_z, k_vz, k_vxy = g.k_z, g.k_vz, g.k_vxy
        k_r_xy, k_w_xy, k_r_z, k_w_z = g.k_r_xy, g.k_w_xy, g.k_r_z, g.k_w_z
        a_max, max_lead = g.gravity_tilt_limit(grav), g.max_yaw_lead
        (t0, x0, y0, z0), (t1, x1, y1, z1), (t2, x2, y2, z2), (t3, x3, y3, z3) = self._ainv
        f_max = MAX_ROTOR_THRUST
        sqrt, cos, sin, atan2, pi = math.sqrt, math.cos, math.sin, math.atan2, math.pi
        qpos = data.qpos[self._qadr : self._qadr + 7]
        qvel = data.qvel[self._vadr : self._vadr + 6]
        ctrl = data.ctrl[self._act]
        yaw_ref = self._yaw_ref
        collided = False
        for _ in range(self.clock.substeps):
            _, _, pz, qw, qx, qy, qz = qpos.tolist()
            vx, vy, vz, wx, wy, wz = qvel.tolist()
            # Rotation matrix (body to world) of the unit quaternion.
            r00 = 1 - 2 * (qy * qy + qz * qz)
            r01 = 2 * (qx * qy - qw * qz)
            r02 = 2 * (qx * qz + qw * qy)
            r10 = 2 * (qx * qy + qw * qz)
            r11 = 1 - 2 * (qx * qx + qz * qz)
            r12 = 2 * (qy * qz - qw * qx)
            r20 = 2 * (qx * qz - qw * qy)
            r21 = 2 * (qy * qz + qw * qx)
            r22 = 1 - 2 * (qx * qx + qy * qy)
            yaw = atan2(r10, r00)
            cy, sy = cos(yaw), sin(yaw)
            # Yaw reference: integrated command, kept within max_yaw_lead of the actual yaw.
            lead = (yaw_ref + r_cmd * dt - yaw + pi) % (2 * pi) - pi
            lead = max_lead if lead > max_lead else (-max_lead if lead < -max_lead else lead)
            yaw_ref = yaw + lead
            # Desired acceleration: heading-frame velocity loop + turn feed-forward, altitude PD.
            ax = k_vxy * (v_cmd * cy - vx) - v_cmd * r_cmd * sy
            ay = k_vxy * (v_cmd * sy - vy) + v_cmd * r_cmd * cy
            a_xy = sqrt(ax * ax + ay * ay)
            if a_xy > a_max:
                ax, ay = ax * a_max / a_xy, ay * a_max / a_xy
            fx, fy = mass * ax, mass * ay
            fz = mass * (grav - k_z * (pz - z_ref) - k_vz * vz)
            thrust = fx * r02 + fy * r12 + fz * r22
            # Desired attitude: b3d along F, b2d = b3d x b1c / |.|, b1d = b2d x b3d.
            fn = sqrt(fx * fx + fy * fy + fz * fz)
            b3x, b3y, b3z = fx / fn, fy / fn, fz / fn
            c1x, c1y = cos(yaw_ref), sin(yaw_ref)
            b2x, b2y, b2z = -b3z * c1y, b3z * c1x, b3x * c1y - b3y * c1x
            n2 = sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
            b2x, b2y, b2z = b2x / n2, b2y / n2, b2z / n2
            b1x, b1y, b1z = b2y * b3z - b2z * b3y, b2z * b3x - b2x * b3z, b2x * b3y - b2y * b3x
            # e_R = vee(Rd^T R - R^T Rd) / 2 from the needed entries of P = Rd^T R.
            p01 = b1x * r01 + b1y * r11 + b1z * r21
            p02 = b1x * r02 + b1y * r12 + b1z * r22
            p10 = b2x * r00 + b2y * r10 + b2z * r20
            p12 = b2x * r02 + b2y * r12 + b2z * r22
            p20 = b3x * r00 + b3y * r10 + b3z * r20
            p21 = b3x * r01 + b3y * r11 + b3z * r21
            # e_W = W - R^T Rd W_d, W_d = (0, 0, r_cmd) in the desired frame, i.e. r_cmd R^T b3d.
            ewx = wx - r_cmd * (r00 * b3x + r10 * b3y + r20 * b3z)
            ewy = wy - r_cmd * (r01 * b3x + r11 * b3y + r21 * b3z)
            ewz = wz - r_cmd * (r02 * b3x + r12 * b3y + r22 * b3z)
            mx = -k_r_xy * 0.5 * (p21 - p12) - k_w_xy * ewx + (jz - jy) * wy * wz
            my = -k_r_xy * 0.5 * (p02 - p20) - k_w_xy * ewy + (jx - jz) * wz * wx
            mz = -k_r_z * 0.5 * (p10 - p01) - k_w_z * ewz + (jy - jx) * wx * wy
            # Allocation without yaw, then the largest yaw moment every rotor can still take.
            f0 = t0 * thrust + x0 * mx + y0 * my
            f1 = t1 * thrust + x1 * mx + y1 * my
            f2 = t2 * thrust + x2 * mx + y2 * my
            f3 = t3 * thrust + x3 * mx + y3 * my
            lo, hi = -math.inf, math.inf
            for fi, zi in ((f0, z0), (f1, z1), (f2, z2), (f3, z3)):
                a, b = -fi / zi, (f_max - fi) / zi
                if a > b:
                    a, b = b, a
                lo, hi = (a if a > lo else lo), (b if b < hi else hi)
            mz = 0.0 if lo > hi else (lo if mz < lo else (hi if mz > hi else mz))
            ctrl[:] = (f0 + z0 * mz, f1 + z1 * mz, f2 + z2 * mz, f3 + z3 * mz)
            mujoco.mj_step(m, data)
            if data.ncon and has_penetrating_contact(data):
                collided = True
        self._yaw_ref = yaw_ref
        mujoco.mj_forward(m, data)
        return collided or has_penetrating_contact(data)


def make_controller(
    name: str,
    scene: CompiledScene,
    drone: DroneSpec = DEFAULT_DRONE,
    clock: SimClock = DEFAULT_CLOCK,
) -> Controller:
    """The controller called ``name`` (one of :data:`CONTROLLERS`) for ``scene``."""
    if name == "ideal":
        return IdealController(scene, drone, clock)
    if name == "quadrotor":
        return QuadrotorController(scene, drone, clock)
    raise ValueError(f"unknown controller {name!r}; choose one of {CONTROLLERS}")
