"""A safety filter for any pilot: its action through the footprint guard.

:class:`FootprintShield` is the frontier expert's :class:`~uav_lerobot.experts.following.
FootprintGuard` run afresh on every step, on the drone's own occupancy grid (built from its
depth observations, never the floor plan) and its pose. Unseen space counts as an obstacle
except within the drone's bounding circle plus :data:`FREE_MARGIN`, so by default the shield keeps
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

The window-frontier pilot applies it to its own actions;
:class:`~uav_lerobot.experts.shield_wrapper.ShieldWrapper` applies it to every action an env is
given, the way every CLI that flies a policy does with ``--shield.margin`` (docs/shield.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from uav_lerobot.experts.following import ActionTest, FootprintGuard
from uav_lerobot.experts.frontier import Sensors

#: How far (m) the way straight on is searched for room to turn (``ShieldConfig.turn_room``):
#: enough to cross a 0.12 m wall from where a 0.9 m doorway starts to cramp the body.
PASSAGE = 1.5
_PASSAGE_STEP = 0.05  # m between the poses checked along it
#: The window-frontier pilot's own margin (m); a shield at it is labelled ``+shield``.
GUARD_MARGIN = 0.01
ESCAPE_HORIZON = 4  # steps an escape move is scored over when the guard holds still
FREE_MARGIN = 0.2  # m: unseen space within the bounding circle + this counts as free
CREEP = 0.05  # a filtered action slower than this (and turning no faster than held_turn) is held


@dataclass(frozen=True)
class ShieldConfig:
    """The footprint shield's flags (``--shield.margin`` and the rest; off unless ``margin``)."""

    # Fly every action through the footprint shield, keeping at least this gap (m) between the
    # body and the walls the drone has mapped (unset: no shield). 0.1 is the best recipe's.
    margin: float | None = None
    # When the shield's escape turns the drone in place, keep turning for up to this many steps
    # until a straight move is accepted (0: one step, the pilot decides again). Breaks the
    # turn-back cycle in which a policy turns into the corner the escape just left.
    turn_steps: int = 0
    # A vetoed action that the shield leaves nearly still and turning no faster than this (a
    # yaw-rate fraction in [0, 1)) counts as held, so the escape is tried (0: no turn at all).
    held_turn: float = 0.0
    # Keep this much room (m) to turn in place: refuse moves forward that end with the body's
    # bounding circle closer to the map, except on a clear straight passage such as a
    # doorway (unset: off).
    turn_room: float | None = None

    def __post_init__(self) -> None:
        if self.margin is not None and not self.margin >= 0:
            raise ValueError(f"--shield.margin must be >= 0 m, got {self.margin}")
        if self.turn_steps < 0:
            raise ValueError(f"--shield.turn_steps must be >= 0, got {self.turn_steps}")
        if not 0.0 <= self.held_turn < 1.0:
            raise ValueError(f"--shield.held_turn must be in [0, 1), got {self.held_turn}")
        if self.turn_room is not None and not self.turn_room >= 0:
            raise ValueError(f"--shield.turn_room must be >= 0 m, got {self.turn_room}")
        options_set = (self.turn_steps, self.held_turn, self.turn_room) != (0, 0.0, None)
        if self.margin is None and options_set:
            raise ValueError(
                "--shield.turn_steps, --shield.held_turn and --shield.turn_room apply to the "
                "shield: give --shield.margin too"
            )

    @property
    def on(self) -> bool:
        """Whether the shield flies (``margin`` is set)."""
        return self.margin is not None

    def flags(self) -> list[str]:
        """The ``--shield.*`` flags that give this configuration to a CLI (none when off)."""
        default = ShieldConfig()
        return [
            f"--shield.{f.name}={getattr(self, f.name)!r}"
            for f in fields(self)
            if getattr(self, f.name) != getattr(default, f.name)
        ]


class FootprintShield:
    """The footprint guard with no memory between steps (module docstring)."""

    def __init__(self, config: ShieldConfig) -> None:
        if config.margin is None:
            raise ValueError("a FootprintShield needs ShieldConfig.margin")
        self.config = config
        self.margin = config.margin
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
        over :data:`ESCAPE_HORIZON` steps, or half as many, down to one, when no move stays clear
        that long. With ``turn_steps``, an escape that turns in place goes on for up to that
        many steps, whatever the pilot asks, until a straight move forward is accepted or the
        turn would touch something. With ``turn_room``, every move forward taken (the pilot's,
        a fallback or an escape) keeps room to turn in place (module docstring)."""
        cfg = self.config
        guard = self._guard_for(s)
        x, y, _ = s.pose
        guard.known_free[:] = False
        guard.mark_free(x, y, s.drone.circumradius + FREE_MARGIN)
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
        if safe != wanted and abs(safe[1]) <= cfg.held_turn and safe[0] < CREEP:
            move = guard.escape(s.states, s.pose, ESCAPE_HORIZON, True, allowed)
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
                self.margin,
                s.dt,
                s.drone.max_forward_speed,
                s.drone.max_yaw_rate,
            )
        return self._guard
