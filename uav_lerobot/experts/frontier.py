"""The scripted frontier-exploration expert (the project's demonstrator and classical baseline).

It sees what a policy could see: its own occupancy grid (``env.runtime.grid.states`` and
``.spec``), its own pose, the live depth line and the drone's limits. It never reads the floor
plan, the explorable mask or the coverage: :func:`sensors` is the only place that reads the env.
Behaviour (docs/frontier_expert.md):

1. spin once in place to see around the spawn;
2. pick a frontier target with :class:`~uav_lerobot.experts.targets.FrontierPlanner`;
3. follow the path with pure pursuit under two safety layers (depth-line speed cap, footprint
   guard on the map), replanning every ``replan_steps`` steps, and at once when the target is
   seen (no longer a frontier), the path is blocked by a newly seen wall, or the drone is stuck;
4. at the viewpoint, turn to the target; if it is still a frontier after ``face_wait`` steps,
   give it up (exclude the cells around it);
5. when no frontier is reachable, spin to reveal, then fall back to the nearest frontier
   reachable with a smaller inflation, given-up ones included; when nothing is left, hover
   (re-checking now and then).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from uav_lerobot.experts.base import ScriptedPilot
from uav_lerobot.experts.following import (
    FollowerConfig,
    FootprintGuard,
    depth_line_speed_cap,
    heading_error,
    pursue,
    turn_command,
)
from uav_lerobot.experts.planning import CostProfile
from uav_lerobot.experts.targets import (
    FrontierPlanner,
    Plan,
    TargetConfig,
    mark_disk,
    target_visible,
)
from uav_lerobot.mapping.grid import GridSpec

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv
    from uav_lerobot.sim.spec import DroneSpec

MODES = ("standard", "challenging")


@dataclass(frozen=True)
class FrontierConfig:
    """Parameters of :class:`FrontierExpert` (metres, seconds, steps)."""

    profile: CostProfile = field(default_factory=CostProfile)
    follower: FollowerConfig = field(default_factory=FollowerConfig)
    targets: TargetConfig = field(default_factory=TargetConfig)
    guard_margin: float = 0.01  # footprint guard: closest allowed (conservative) gap to the map
    lane_margin: float = 0.03  # depth-line cap: lane half-width beyond the body's
    stop_margin: float = 0.10  # depth-line cap: gap kept to the obstacle ahead
    reaction_time: float = 0.8  # depth-line cap: reach that gap in this time at the cap
    fallback_clearance: float = 0.31  # inflation when nothing is reachable with the profile's
    replan_steps: int = 8
    reach_radius: float = 0.3  # the viewpoint is reached this close
    vanish_radius: float = 0.5  # the target is gone when no frontier cell is this close to it
    give_up_radius: float = 0.3  # frontier cells abandoned around a target that stays unseen
    face_tolerance: float = 0.15  # rad: facing the target
    face_wait: int = 3  # steps looking at a target before giving it up
    stuck_steps: int = 40  # no translation for this many steps: give the target up
    blocked_steps: int = 2  # guard refusals in a row before an escape move ...
    escape_steps: int = 4  # ... held for this many steps
    initial_spin: bool = True
    spawn_clearance: float = 0.2  # free gap assumed around the bounding circle at the spawn


def frontier_config(mode: str = "standard") -> FrontierConfig:
    """The preset of a mode: ``standard`` (centred paths, careful in doorways) or
    ``challenging`` (smaller inflation, paths hugging the walls, faster through doorways)."""
    if mode == "standard":
        return FrontierConfig()
    if mode == "challenging":
        return FrontierConfig(
            profile=CostProfile(
                min_clearance=0.33,
                comfort_clearance=0.6,
                near_weight=2.0,
                turn_clearance=0.5,
                hug_clearance=0.6,
                hug_span=0.6,
                far_weight=1.5,
                speed=0.9,
            ),
            targets=TargetConfig(view_clearance=0.6),
            follower=FollowerConfig(
                lookahead=0.5, narrow_clearance=0.5, narrow_forward=1.0, narrow_stop_heading=0.3
            ),
            guard_margin=0.005,
            lane_margin=0.02,
            stop_margin=0.06,
            reaction_time=0.5,
        )
    raise ValueError(f"mode must be one of {MODES}, got {mode!r}")


@dataclass(frozen=True)
class Sensors:
    """What the expert reads each step: its own map, pose, depth line and limits."""

    states: np.ndarray  # the drone's occupancy grid (CellState codes), never the floor plan
    spec: GridSpec
    pose: tuple[float, float, float]  # x, y, yaw
    depth: np.ndarray  # live depth line: forward distances (m)
    ranges: np.ndarray  # Euclidean ranges (m)
    hit: np.ndarray
    azimuths: np.ndarray  # ray azimuths in the body frame (rad, left positive)
    drone: DroneSpec
    dt: float  # policy step (s)


def sensors(env: ExploreEnv) -> Sensors:
    """The only reads the expert makes from ``env`` (no floor plan, no explorable mask)."""
    rt = env.runtime
    x, y, _, yaw = rt.world.pose
    scan = env.last_line_scan
    return Sensors(
        states=rt.grid.states,
        spec=rt.grid.spec,
        pose=(float(x), float(y), float(yaw)),
        depth=scan.depth,
        ranges=scan.ranges,
        hit=scan.hit,
        azimuths=rt.camera.line_azimuths,
        drone=env.drone,
        dt=env.clock.policy_dt,
    )


def lane_cap(s: Sensors, lane_margin: float, stop_margin: float, reaction_time: float) -> float:
    """:func:`depth_line_speed_cap` for the drone's body on the live depth line of ``s``."""
    hx, hy, _ = s.drone.half_size
    return depth_line_speed_cap(
        s.depth,
        s.ranges,
        s.azimuths,
        hy,
        hx,
        lane_margin,
        stop_margin,
        reaction_time,
        s.drone.max_forward_speed,
    )


def _closest(points: np.ndarray, others: np.ndarray) -> float:
    """Least distance between two sets of 2-D points."""
    d2 = ((points[:, None, :] - others[None, :, :]) ** 2).sum(axis=2)
    return float(np.sqrt(d2.min()))


@dataclass
class _Episode:
    """Per-episode state of the expert."""

    planner: FrontierPlanner
    guard: FootprintGuard
    excluded: np.ndarray  # frontier cells given up (skipped unless nothing else is left)
    abandoned: np.ndarray  # given up even with the fallback inflation (always skipped)
    history: deque[tuple[float, float]]
    since_replan: int = 0
    spin_left: int = 0
    spin_dir: float = 1.0
    blocked: int = 0
    escape: tuple[float, float] = (0.0, 0.0)  # the escape move being held ...
    escape_left: int = 0  # ... for this many more steps
    spun_since_target: bool = False
    finished: bool = False
    idle_steps: int = 0


class FrontierExpert(ScriptedPilot):
    """Frontier-exploration expert (module docstring).

    ``kind`` is ``frontier`` or ``frontier_challenging``. Deterministic for a given ``seed`` and
    env seed; ``seed=None`` disables the gain jitter and always spins counter-clockwise first.
    :attr:`plan` is the current target and path; :attr:`replans` counts target searches.
    """

    def __init__(
        self, mode: str = "standard", seed: int | None = None, config: FrontierConfig | None = None
    ) -> None:
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        self.mode = mode
        self.config = config if config is not None else frontier_config(mode)
        self.kind = "frontier" if mode == "standard" else f"frontier_{mode}"
        self.seed = seed
        self._rng = np.random.default_rng(seed) if seed is not None else None
        self.plan: Plan | None = None
        self.replans = 0
        self._ep: _Episode | None = None

    def reset(self, env: ExploreEnv) -> None:
        """Forget the previous episode; start with a spin in place if configured."""
        s = sensors(env)
        cfg = self.config
        hx, hy, _ = s.drone.half_size
        guard = FootprintGuard(
            s.spec,
            (hx, hy),
            cfg.guard_margin,
            s.dt,
            s.drone.max_forward_speed,
            s.drone.max_yaw_rate,
        )
        # A valid spawn leaves the bounding circle clear (the task's spawn rule), so the drone
        # may turn there before it has seen around itself.
        guard.mark_free(s.pose[0], s.pose[1], s.drone.circumradius + cfg.spawn_clearance)
        self._ep = _Episode(
            planner=FrontierPlanner(s.spec, cfg.targets),
            guard=guard,
            excluded=np.zeros(s.spec.shape, dtype=bool),
            abandoned=np.zeros(s.spec.shape, dtype=bool),
            history=deque(maxlen=cfg.stuck_steps),
        )
        self.plan = None
        self.replans = 0
        if cfg.initial_spin:
            self._start_spin(s)

    @property
    def finished(self) -> bool:
        """True while no frontier is left (the expert hovers)."""
        return self._ep is not None and self._ep.finished

    def replan(self, env: ExploreEnv) -> Plan | None:
        """Search a target now (as the expert does when it replans) and return the plan."""
        if self._ep is None:
            self.reset(env)
        self._replan(sensors(env))
        return self.plan

    # ------------------------------------------------------------------ acting
    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The action for the current step, float32 ``(forward, yaw_rate)`` within bounds."""
        if self._ep is None:
            self.reset(env)
        ep, s = self._ep, sensors(env)
        ep.guard.mark_free(s.pose[0], s.pose[1], min(s.drone.half_size[:2]))
        ep.history.append(s.pose[:2])
        action = self._command(s)
        return np.array([np.clip(action[0], 0.0, 1.0), np.clip(action[1], -1.0, 1.0)], np.float32)

    def _command(self, s: Sensors) -> tuple[float, float]:
        """This step's action before clipping to the box: an escape move while one runs, else
        the decided action through the safety layers (subclasses fly other commands)."""
        return self._escaping(s) if self._ep.escape_left > 0 else self._guarded(s)

    def _guarded(self, s: Sensors) -> tuple[float, float]:
        """The decided action through the safety layers; starts an escape when held still."""
        ep, cfg = self._ep, self.config
        forward, turn = self._decide(s)
        forward = min(forward, self._lane_cap(s))
        safe = ep.guard.filter(s.states, s.pose, (forward, turn))
        if safe != (forward, turn) and ep.spin_left > 0:
            ep.spin_dir = -ep.spin_dir
        if safe != (0.0, 0.0) or (forward, turn) == (0.0, 0.0):
            ep.blocked = 0
            return safe
        ep.blocked += 1
        if self.plan is not None and self.plan.facing:
            # No room to turn towards the target here: leave it for later.
            self._give_up(self.plan, s.spec)
            self.plan = None
            ep.since_replan = cfg.replan_steps
        elif ep.blocked >= cfg.blocked_steps:
            move = ep.guard.escape(s.states, s.pose, cfg.escape_steps)
            if move is not None:
                ep.escape, ep.escape_left = move, cfg.escape_steps
                return self._escaping(s)
        return safe

    def _escaping(self, s: Sensors) -> tuple[float, float]:
        """Hold the escape move for its steps (under the depth-line cap, while its gap stays
        non-negative), then replan from where it led."""
        ep = self._ep
        ep.escape_left -= 1
        move = (min(ep.escape[0], self._lane_cap(s)), ep.escape[1])
        points = ep.guard.nearby_obstacles(s.states, s.pose[0], s.pose[1])
        if ep.guard.step_clearance(points, s.pose, move) < 0.0:
            ep.escape_left = 0
            move = (0.0, 0.0)
        if ep.escape_left == 0:
            ep.blocked = 0
            self.plan = None
        return move

    def _decide(self, s: Sensors) -> tuple[float, float]:
        """``(forward, yaw_rate)`` before the safety layers."""
        ep, cfg = self._ep, self.config
        if ep.spin_left > 0:
            ep.spin_left -= 1
            return 0.0, ep.spin_dir
        if ep.finished:
            ep.idle_steps += 1
            if ep.idle_steps % (4 * cfg.replan_steps):
                return 0.0, 0.0
            ep.finished = False
        ep.since_replan += 1
        if self._needs_replan(s):
            self._replan(s)
            if ep.spin_left > 0:
                return self._decide(s)
        plan = self.plan
        if plan is None:
            return 0.0, 0.0
        x, y, _ = s.pose
        if plan.tracker.advance(x, y) < cfg.reach_radius:
            plan.facing = True
        if plan.facing:
            return self._face(s, plan)
        return self._follow(s, plan)

    def _follow(self, s: Sensors, plan: Plan) -> tuple[float, float]:
        """The action that flies along ``plan``'s path: pure pursuit (turns in place when the
        heading error is large)."""
        clearance = self._clearance_at(s)
        return pursue(plan.tracker, s.pose, clearance, self.config.follower, s.drone.max_yaw_rate)

    def _face(self, s: Sensors, plan: Plan) -> tuple[float, float]:
        """Turn towards the target; give it up if it is still a frontier after looking at it."""
        x, y, yaw = s.pose
        error = heading_error(x, y, yaw, *plan.target_xy)
        if abs(error) <= self.config.face_tolerance:
            plan.faced_steps += 1
            if plan.faced_steps > self.config.face_wait:
                self._give_up(plan, s.spec)
                self.plan = None
                self._ep.since_replan = self.config.replan_steps  # replan next step
        return self._turn_to(s, error)

    def _turn_to(self, s: Sensors, error: float) -> tuple[float, float]:
        """The action that faces a target ``error`` rad off the heading: a turn in place."""
        return 0.0, turn_command(error, self.config.follower.yaw_gain, s.drone.max_yaw_rate)

    def _lane_cap(self, s: Sensors) -> float:
        cfg = self.config
        return lane_cap(s, cfg.lane_margin, cfg.stop_margin, cfg.reaction_time)

    def _clearance_at(self, s: Sensors) -> float:
        clearance = self._ep.planner.clearance
        if clearance is None:
            return math.inf
        iy, ix = s.spec.world_to_cell(s.pose[0], s.pose[1])
        return float(clearance[int(iy), int(ix)])

    def _start_spin(self, s: Sensors) -> None:
        ep = self._ep
        ep.history.clear()
        ep.spin_left = math.ceil(2 * math.pi / (s.drone.max_yaw_rate * s.dt))
        if self._rng is not None:
            ep.spin_dir = 1.0 if self._rng.random() < 0.5 else -1.0

    # ------------------------------------------------------------------ replanning triggers
    def _needs_replan(self, s: Sensors) -> bool:
        plan, cfg = self.plan, self.config
        if plan is None:
            return True
        if not plan.facing and self._path_blocked(s, plan):
            return True
        if self._stuck():
            self._give_up(plan, s.spec)
            self._ep.history.clear()
            return True
        if not plan.facing and self._clearance_at(s) < cfg.profile.turn_clearance:
            return False  # no room to turn here (a doorway): go on through it first
        if self._ep.since_replan >= cfg.replan_steps:
            return True
        return not target_visible(s.states, plan.target, cfg.vanish_radius / s.spec.resolution)

    def _path_blocked(self, s: Sensors, plan: Plan) -> bool:
        """Whether a wall seen now lies closer to the rest of the path than the inflation, or
        to the goal than the room it needs to turn there."""
        if not s.hit.any():
            return False
        x, y, yaw = s.pose
        angles = yaw + s.azimuths[s.hit]
        r = s.ranges[s.hit]
        hits = np.stack((x + r * np.cos(angles), y + r * np.sin(angles)), axis=1)
        # A cell centre may lie res / sqrt(2) from the surface point that made it OCCUPIED.
        slack = 0.8 * s.spec.resolution
        i = plan.tracker.index
        rest = plan.tracker.points[i:][plan.watched[i:]]
        if rest.shape[0] and _closest(rest, hits) < self.config.profile.min_clearance - slack:
            return True
        goal = plan.tracker.points[-1:]
        room = self.config.targets.view_clearance - slack
        return plan.roomy_goal and _closest(goal, hits) < room

    def _stuck(self) -> bool:
        """No translation over the last ``stuck_steps`` steps (spins excepted)."""
        h = self._ep.history
        if len(h) < h.maxlen:
            return False
        xy = np.array(h)
        return bool(np.ptp(xy[:, 0]) < 0.1 and np.ptp(xy[:, 1]) < 0.1)

    def _give_up(self, plan: Plan, spec: GridSpec) -> None:
        mask = self._ep.abandoned if plan.relaxed else self._ep.excluded
        mark_disk(mask, plan.target, self.config.give_up_radius / spec.resolution)

    # ------------------------------------------------------------------ planning
    def _replan(self, s: Sensors) -> None:
        """Pick a new target and path; spin or relax the inflation when nothing is reachable."""
        ep, cfg = self._ep, self.config
        ep.since_replan = 0
        self.replans += 1
        previous = self.plan
        known = ep.guard.known_free
        plan = ep.planner.plan(
            s.states, s.pose, cfg.profile, ep.excluded | ep.abandoned, known, previous, self._rng
        )
        if plan is None and not ep.spun_since_target:
            ep.spun_since_target = True
            self.plan = None
            self._start_spin(s)
            return
        if plan is None:
            relaxed = replace(cfg.profile, min_clearance=cfg.fallback_clearance)
            plan = ep.planner.plan(
                s.states, s.pose, relaxed, ep.abandoned, known, previous, nearest=True
            )
            if plan is not None:
                plan.relaxed = True
        if plan is None:
            ep.finished = True
            ep.idle_steps = 0
        else:
            ep.spun_since_target = False
        self.plan = plan
