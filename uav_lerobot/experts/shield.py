"""A safety filter for any pilot: its action through the footprint guard.

:class:`FootprintShield` is the frontier expert's :class:`~uav_lerobot.experts.following.
FootprintGuard` run afresh on every step, on the drone's own occupancy grid (built from its
depth observations, never the floor plan) and its pose. Unseen space counts as an obstacle
except within the drone's bounding circle plus ``free_margin``, so by default the shield keeps
no memory between steps. An action whose next step would bring the body closer than ``margin``
to a mapped wall is slowed, stripped of its turn or held; when that leaves the drone (nearly)
still, the guard's escape move is taken instead.

With ``ShieldConfig.turn_steps`` the shield keeps one piece of state: an escape that turns in
place goes on, overriding the pilot, until a straight move forward is accepted (at most that many
steps). Without it a policy that wants to turn into a corner and an escape that turns it the
other way undo each other on every step, and the drone sits there for the rest of the episode.

With ``ShieldConfig.recover_after`` it also counts the steps since the drone's own map last grew.
After that many, it flies a recovery whatever the pilot asks: a turn in place towards the most
open heading on the map, then straight along it for up to ``recover_distance``. A later
recovery before the map grows again avoids the headings already tried from about the same place.
This breaks the stalls in which a deterministic memoryless pilot and the shield hold each other
for the rest of an episode (the pilot asks for the same vetoed action from the same pose). It
reads only the drone's map and pose, never the floor plan, and it does not seek frontiers.
Call :meth:`FootprintShield.reset` when an episode starts.

The window-frontier pilot applies it to its own actions; :class:`ShieldedPilot` applies it to
any other pilot's, e.g. a trained policy in ``uav-eval --shield=true`` (docs/evaluation.md);
``ExploreEnv(shield_margin=...)`` applies it inside the env, to every action it is given (the
training envs of ``uav-finetune --env.shield_margin``, docs/sac.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from uav_lerobot.experts.base import EpisodeControl, Pilot
from uav_lerobot.experts.following import FootprintGuard
from uav_lerobot.experts.frontier import Sensors, sensors
from uav_lerobot.mapping.cells import CellState
from uav_lerobot.sim.controllers import wrap_angle

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv


@dataclass(frozen=True)
class ShieldConfig:
    """Parameters of :class:`FootprintShield` (metres, steps)."""

    margin: float = 0.01  # closest allowed (conservative) gap between the body and the map
    escape_horizon: int = 4  # steps an escape move is scored over when the guard holds still
    free_margin: float = 0.2  # unseen space within the bounding circle + this counts as free
    creep: float = 0.05  # a filtered action slower than this, without a turn, counts as held
    # ... and with a turn no faster than this (a yaw-rate fraction; 0: only no turn at all).
    # A policy that pushes into a wall with a small turn is otherwise never given the escape.
    held_turn: float = 0.0
    # When the escape is a turn in place, keep turning that way for up to this many steps,
    # until a straight move forward is accepted, instead of handing back to the pilot after one
    # step (0: memoryless). Breaks the two-step cycle in which a policy turns back into the
    # corner the escape just turned it out of (docs/evaluation.md).
    turn_steps: int = 0
    # After this many steps in which the drone's map grew by fewer than `progress_cells` cells,
    # fly a recovery (module docstring) whatever the pilot asks (0: never).
    recover_after: int = 0
    recover_distance: float = 2.0  # longest straight flight of a recovery (m)
    progress_cells: int = 10  # new mapped cells that count as progress (10 cells: 0.1 m2)

    def __post_init__(self) -> None:
        if self.margin < 0:
            raise ValueError(f"margin must be >= 0, got {self.margin}")
        if self.turn_steps < 0:
            raise ValueError(f"turn_steps must be >= 0, got {self.turn_steps}")
        if not 0.0 <= self.held_turn < 1.0:
            raise ValueError(f"held_turn must be in [0, 1), got {self.held_turn}")
        if self.recover_after < 0:
            raise ValueError(f"recover_after must be >= 0, got {self.recover_after}")
        if not self.recover_distance > 0 or self.progress_cells < 1:
            raise ValueError(
                "recover_distance must be > 0 and progress_cells >= 1, got "
                f"{self.recover_distance} and {self.progress_cells}"
            )


def shield_from_flags(
    prefix: str, margin: float, turn_steps: int, held_turn: float, recover_after: int = 0
) -> ShieldConfig:
    """The :class:`ShieldConfig` of a CLI's ``--<prefix>shield_margin``,
    ``--<prefix>shield_turn_steps``, ``--<prefix>shield_held_turn`` and
    ``--<prefix>shield_recover_after``; a bad value raises ``ValueError`` naming its flag."""
    try:
        return ShieldConfig(
            margin=margin, turn_steps=turn_steps, held_turn=held_turn, recover_after=recover_after
        )
    except ValueError as e:
        raise ValueError(f"--{prefix}shield_{e}") from None


#: Headings a recovery may take, relative to the drone's yaw, in order of preference (the
#: smallest turn first, left before right): every 30 degrees.
_RECOVERY_TURNS = tuple(
    sign * math.radians(30 * k) for k in range(7) for sign in ((1,) if k in (0, 6) else (1, -1))
)
_TRIED_RADIUS = 1.0  # a heading tried from within this distance (m) counts as tried here
_TRIED_ANGLE = math.radians(45)  # ... and so does any heading within this angle of it
_UNKNOWN = int(CellState.UNKNOWN)


def _turn_in(turn: float, direction: float) -> float:
    """The angle (rad, >= 0) turned in ``direction`` (+1 left, -1 right) to change the yaw by
    ``turn`` (in [-pi, pi])."""
    return (direction * turn) % (2 * math.pi)


@dataclass
class _Recovery:
    """A recovery in progress: the world heading to face, then the straight steps left."""

    heading: float
    straight_steps: int
    direction: float  # of the turn in place to the heading: +1 left, -1 right


class FootprintShield:
    """The footprint guard with no memory between steps (module docstring)."""

    def __init__(self, config: ShieldConfig | None = None) -> None:
        self.config = config or ShieldConfig()
        self._guard: FootprintGuard | None = None
        self._turn = 0.0  # yaw rate of the escape turn in progress
        self._turns_left = 0  # steps it may still go on (only with turn_steps)
        self._mapped = -1  # mapped cells when the map last grew by progress_cells
        self._idle = 0  # steps since then
        self._recovery: _Recovery | None = None
        self._tried: list[tuple[float, float, float]] = []  # (x, y, heading) since then

    def reset(self) -> None:
        """Forget an escape turn or a recovery in progress and the map's growth; call it when
        an episode starts."""
        self._turns_left = 0
        self._mapped, self._idle = -1, 0
        self._recovery = None
        self._tried.clear()

    def filter(self, s: Sensors, action: np.ndarray) -> np.ndarray:
        """``action`` ``(forward, yaw rate)`` if its next step keeps the body ``margin`` from
        the mapped walls, else the guard's slower or straighter fallback; when the guard leaves
        the drone (nearly) still, turning no faster than ``held_turn``, its escape move, scored
        over ``escape_horizon`` steps, or half as many, down to one, when no move stays clear
        that long. With ``turn_steps``, an escape that turns in place goes on for up to that
        many steps, whatever the pilot asks, until a straight move forward is accepted or the
        turn would touch something. With ``recover_after``, a recovery when the map has not
        grown for that many steps (module docstring)."""
        cfg = self.config
        guard = self._guard_for(s)
        x, y, _ = s.pose
        guard.known_free[:] = False
        guard.mark_free(x, y, s.drone.circumradius + cfg.free_margin)
        if cfg.recover_after:
            move = self._recovery_move(guard, s)
            if move is not None:
                self._turns_left = 0
                return np.array(move, np.float32)
        if self._turns_left > 0 and self._keeps_turning(guard, s):
            self._turns_left -= 1
            return np.array((0.0, self._turn), np.float32)
        self._turns_left = 0
        wanted = (float(action[0]), float(action[1]))
        safe = guard.filter(s.states, s.pose, wanted)
        # vetoed, and left (nearly) still
        if safe != wanted and abs(safe[1]) <= cfg.held_turn and safe[0] < cfg.creep:
            move = guard.escape(s.states, s.pose, cfg.escape_horizon, shorter=True)
            safe = safe if move is None else move
            if move is not None and move[0] == 0.0 and cfg.turn_steps > 0:
                self._turn, self._turns_left = move[1], cfg.turn_steps - 1
        return np.array(safe, np.float32)

    def _keeps_turning(self, guard: FootprintGuard, s: Sensors) -> bool:
        """Whether the escape turn in progress goes on: a straight move forward is still vetoed
        and one more step of the turn stays clear of the map."""
        straight = (0.5, 0.0)
        if guard.filter(s.states, s.pose, straight) == straight:
            return False
        points = guard.nearby_obstacles(s.states, s.pose[0], s.pose[1])
        return (
            points.shape[0] == 0 or guard.step_clearance(points, s.pose, (0.0, self._turn)) >= 0.0
        )

    def _recovery_move(self, guard: FootprintGuard, s: Sensors) -> tuple[float, float] | None:
        """This step's move of the recovery in progress, or of one that starts now because the
        map has not grown for ``recover_after`` steps; None when there is none. Its turn ends
        where it would touch something, its straight flight as soon as the guard would change
        it."""
        cfg = self.config
        mapped = s.states.size - int(np.count_nonzero(s.states == _UNKNOWN))
        if mapped >= self._mapped + cfg.progress_cells:
            self._mapped, self._idle = mapped, 0
            self._tried.clear()
        else:
            self._idle += 1
        if self._recovery is None and self._idle >= cfg.recover_after:
            self._idle = 0
            self._recovery = self._plan_recovery(guard, s)
        r = self._recovery
        if r is None:
            return None
        x, y, yaw = s.pose
        error = wrap_angle(r.heading - yaw)
        step = s.drone.max_yaw_rate * s.dt
        if abs(error) > 1e-3:
            # like an escape turn, it may pass closer than the margin but never touch
            points = guard.nearby_obstacles(s.states, x, y)
            turn = (0.0, r.direction * min(1.0, _turn_in(error, r.direction) / step))
            if points.shape[0] == 0 or guard.step_clearance(points, s.pose, turn) >= 0.0:
                return turn
            r.heading = yaw  # the turn is blocked: go straight from here if that is clear
        straight = (1.0, 0.0)
        if r.straight_steps > 0 and guard.filter(s.states, s.pose, straight) == straight:
            r.straight_steps -= 1
            return straight
        self._recovery, self._idle = None, 0  # the pilot has recover_after steps again
        return None

    def _plan_recovery(self, guard: FootprintGuard, s: Sensors) -> _Recovery | None:
        """The most open heading that a turn in place can reach without touching the map: the
        one along which the footprint, moved straight out one forward step at a time, stays
        clear of the map (no closer than ``margin``, or than now) for the most steps, up to
        ``recover_distance``; the smallest turn among equals, and none within 45 degrees of a
        heading already tried from within 1 m. None when no such heading is clear for two
        steps."""
        cfg = self.config
        x, y, yaw = s.pose
        reach = self._turn_reach(guard, s)
        tried = [h for tx, ty, h in self._tried if math.hypot(tx - x, ty - y) <= _TRIED_RADIUS]
        candidates = []
        for turn in _RECOVERY_TURNS:
            if any(abs(wrap_angle(yaw + turn - h)) <= _TRIED_ANGLE for h in tried):
                continue
            ways = [d for d in (1.0, -1.0) if _turn_in(turn, d) <= reach[d] + 1e-9]
            if ways:
                candidates.append((yaw + turn, min(ways, key=lambda d: _turn_in(turn, d))))
        if not candidates:
            return None
        spacing = s.drone.max_forward_speed * s.dt
        n = max(1, math.floor(cfg.recover_distance / spacing + 1e-9))
        far = cfg.recover_distance + s.drone.circumradius + cfg.margin + s.spec.resolution
        points = guard.nearby_obstacles(s.states, x, y, reach=far)
        needed = min(cfg.margin, guard.clearance(points, x, y, yaw)) - 1e-6
        poses = [
            (x + d * math.cos(h), y + d * math.sin(h), h)
            for h, _ in candidates
            for d in spacing * np.arange(1, n + 1)
        ]
        clear = guard.clearances(points, poses).reshape(len(candidates), n) >= needed
        runs = np.cumprod(clear, axis=1).sum(axis=1)
        best = int(np.argmax(runs))
        if runs[best] < 2:
            return None
        heading, direction = candidates[best]
        self._tried.append((x, y, heading))
        return _Recovery(heading=heading, straight_steps=int(runs[best]), direction=direction)

    @staticmethod
    def _turn_reach(guard: FootprintGuard, s: Sensors) -> dict[float, float]:
        """How far (rad, up to a full turn) the drone can turn in place to the left (+1) and to
        the right (-1) before its footprint would touch the map, checked every half step."""
        x, y, yaw = s.pose
        points = guard.nearby_obstacles(s.states, x, y)
        half = 0.5 * s.drone.max_yaw_rate * s.dt
        k = np.arange(1, math.ceil(2 * math.pi / half) + 1)
        reach = {}
        for direction in (1.0, -1.0):
            angles = np.minimum(k * half, 2 * math.pi)
            gaps = guard.clearances(points, [(x, y, yaw + direction * a) for a in angles])
            clear = int(np.cumprod(gaps >= 0.0).sum())  # half steps clear in a row
            reach[direction] = float(angles[clear - 1]) if clear else 0.0
        return reach

    def _guard_for(self, s: Sensors) -> FootprintGuard:
        """The guard for this grid (rebuilt when the grid changes; it keeps no state that
        outlives a step)."""
        if self._guard is None or self._guard.spec != s.spec:
            hx, hy, _ = s.drone.half_size
            self._guard = FootprintGuard(
                s.spec,
                (hx, hy),
                self.config.margin,
                s.dt,
                s.drone.max_forward_speed,
                s.drone.max_yaw_rate,
            )
        return self._guard


class ShieldedPilot:
    """Any :class:`~uav_lerobot.experts.base.Pilot` with its actions through a
    :class:`FootprintShield`; everything else is the wrapped pilot's."""

    def __init__(self, pilot: Pilot, shield: FootprintShield | None = None) -> None:
        self.pilot = pilot
        self.shield = shield or FootprintShield()
        self.kind = pilot.kind
        self.realtime = pilot.realtime
        #: Steps whose action the shield changed in the current episode.
        self.interventions = 0

    def wait_for_start(self) -> bool:
        """The wrapped pilot's."""
        return self.pilot.wait_for_start()

    def reset(self, env: ExploreEnv) -> None:
        """Reset the wrapped pilot, the shield and the intervention count."""
        self.interventions = 0
        self.shield.reset()
        self.pilot.reset(env)

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The wrapped pilot's action, filtered by the shield."""
        wanted = np.asarray(self.pilot.act(env, obs), dtype=np.float32)
        safe = self.shield.filter(sensors(env), wanted)
        self.interventions += int(not np.array_equal(safe, wanted))
        return safe

    def control(self) -> EpisodeControl:
        """The wrapped pilot's."""
        return self.pilot.control()

    def close(self) -> None:
        """Close the wrapped pilot."""
        self.pilot.close()
