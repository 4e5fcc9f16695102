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
Call :meth:`FootprintShield.reset` when an episode starts.

With ``ShieldConfig.turn_room`` the shield also keeps room to turn in place. A move forward may
not end where the disk the body sweeps turning in place comes closer than ``turn_room`` m to the
map (or, where it already does, closer than now), unless the way straight on from where it ends
stays clear up to such room within ``PASSAGE`` m: a doorway or gap the drone flies through.
Without it the drone can creep, one vetoed-then-slowed step at a time, into a pose beside a
doorway where no turn and no move forward is clear, and the action space has no reverse.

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
from uav_lerobot.experts.following import ActionTest, FootprintGuard
from uav_lerobot.experts.frontier import Sensors, sensors

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv

#: How far (m) the way straight on is searched for room to turn (``ShieldConfig.turn_room``):
#: enough to cross a 0.12 m wall from where a 0.9 m doorway starts to cramp the body.
PASSAGE = 1.5
_PASSAGE_STEP = 0.05  # m between the poses checked along it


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
    # Keep room to turn in place: refuse moves forward that end with the body's bounding
    # circle closer than this (m) to the map (or than now), except on a clear straight
    # passage to such room (module docstring; None: off).
    turn_room: float | None = None

    def __post_init__(self) -> None:
        if self.margin < 0:
            raise ValueError(f"margin must be >= 0, got {self.margin}")
        if self.turn_steps < 0:
            raise ValueError(f"turn_steps must be >= 0, got {self.turn_steps}")
        if not 0.0 <= self.held_turn < 1.0:
            raise ValueError(f"held_turn must be in [0, 1), got {self.held_turn}")
        if self.turn_room is not None and self.turn_room < 0:
            raise ValueError(f"turn_room must be >= 0, got {self.turn_room}")


def shield_from_flags(
    prefix: str, margin: float, turn_steps: int, held_turn: float, turn_room: float | None = None
) -> ShieldConfig:
    """The :class:`ShieldConfig` of a CLI's ``--<prefix>shield_margin``,
    ``--<prefix>shield_turn_steps``, ``--<prefix>shield_held_turn`` and
    ``--<prefix>shield_turn_room``; a bad value raises ``ValueError`` naming its flag."""
    try:
        return ShieldConfig(
            margin=margin, turn_steps=turn_steps, held_turn=held_turn, turn_room=turn_room
        )
    except ValueError as e:
        raise ValueError(f"--{prefix}shield_{e}") from None


class FootprintShield:
    """The footprint guard with no memory between steps (module docstring)."""

    def __init__(self, config: ShieldConfig | None = None) -> None:
        self.config = config or ShieldConfig()
        self._guard: FootprintGuard | None = None
        self._turn = 0.0  # yaw rate of the escape turn in progress
        self._turns_left = 0  # steps it may still go on (only with turn_steps)

    def reset(self) -> None:
        """Forget an escape turn in progress; call it when an episode starts."""
        self._turns_left = 0

    def filter(self, s: Sensors, action: np.ndarray) -> np.ndarray:
        """``action`` ``(forward, yaw rate)`` if its next step keeps the body ``margin`` from
        the mapped walls, else the guard's slower or straighter fallback; when the guard leaves
        the drone (nearly) still, turning no faster than ``held_turn``, its escape move, scored
        over ``escape_horizon`` steps, or half as many, down to one, when no move stays clear
        that long. With ``turn_steps``, an escape that turns in place goes on for up to that
        many steps, whatever the pilot asks, until a straight move forward is accepted or the
        turn would touch something. With ``turn_room``, every move forward taken (the pilot's,
        a fallback or an escape) keeps room to turn in place (module docstring)."""
        cfg = self.config
        guard = self._guard_for(s)
        x, y, _ = s.pose
        guard.known_free[:] = False
        guard.mark_free(x, y, s.drone.circumradius + cfg.free_margin)
        allowed = (
            None if cfg.turn_room is None else self._keeps_room_to_turn(guard, s, cfg.turn_room)
        )
        if self._turns_left > 0 and self._keeps_turning(guard, s, allowed):
            self._turns_left -= 1
            return np.array((0.0, self._turn), np.float32)
        self._turns_left = 0
        wanted = (float(action[0]), float(action[1]))
        safe = guard.filter(s.states, s.pose, wanted, allowed)
        # vetoed, and left (nearly) still
        if safe != wanted and abs(safe[1]) <= cfg.held_turn and safe[0] < cfg.creep:
            move = guard.escape(s.states, s.pose, cfg.escape_horizon, True, allowed)
            safe = safe if move is None else move
            if move is not None and move[0] == 0.0 and cfg.turn_steps > 0:
                self._turn, self._turns_left = move[1], cfg.turn_steps - 1
        return np.array(safe, np.float32)

    def _keeps_turning(self, guard: FootprintGuard, s: Sensors, allowed: ActionTest | None) -> bool:
        """Whether the escape turn in progress goes on: a straight move forward is still vetoed
        and one more step of the turn stays clear of the map."""
        straight = (0.5, 0.0)
        if guard.filter(s.states, s.pose, straight, allowed) == straight:
            return False
        points = guard.nearby_obstacles(s.states, s.pose[0], s.pose[1])
        return (
            points.shape[0] == 0 or guard.step_clearance(points, s.pose, (0.0, self._turn)) >= 0.0
        )

    @staticmethod
    def _keeps_room_to_turn(guard: FootprintGuard, s: Sensors, room: float) -> ActionTest:
        """The test of ``turn_room`` (``room`` m) at this pose: whether one step of an action
        ends with room to turn in place of at least ``min(room, room now)``, or on a clear
        straight passage to ``room`` (turns in place always pass: the centre stays put)."""
        x, y, _ = s.pose
        points = guard.nearby_obstacles(s.states, x, y)
        now = float(guard.turning_rooms(points, np.array([(x, y)]))[0])
        needed = min(room, now) - 1e-6

        def allowed(action: tuple[float, float]) -> bool:
            if action[0] <= 0.0:
                return True
            end = guard.step_end(s.pose, action)
            after = float(guard.turning_rooms(points, np.array([end[:2]]))[0])
            return after >= needed or FootprintShield._is_passage(guard, s, end, room)

        return allowed

    @staticmethod
    def _is_passage(
        guard: FootprintGuard, s: Sensors, start: tuple[float, float, float], room: float
    ) -> bool:
        """Whether flying straight on from ``start`` reaches room to turn of at least ``room``
        m within :data:`PASSAGE` m, its footprint clear of the map all the way."""
        x, y, yaw = start
        window = PASSAGE + s.drone.circumradius + room + guard.spec.resolution
        points = guard.nearby_obstacles(s.states, x, y, window)
        along = np.arange(1, round(PASSAGE / _PASSAGE_STEP) + 1) * _PASSAGE_STEP
        poses = [(x + d * math.cos(yaw), y + d * math.sin(yaw), yaw) for d in along]
        rooms = guard.turning_rooms(points, np.array(poses)[:, :2])
        roomy = np.flatnonzero(rooms >= room)
        if roomy.size == 0:
            return False
        return bool(guard.clearances(points, [start, *poses[: roomy[0] + 1]]).min() >= 0.0)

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
