"""The smooth-turn expert: frontier exploration flown with actions that are smooth in what it sees.

Behaviour cloning fits labels that are a smooth function of the observation. The frontier expert
(:mod:`uav_lerobot.experts.frontier`) stops and turns in place (at its viewpoints, on large
heading errors, in its spins) and its footprint guard vetoes actions, so its labels jump between
"stop" and full turns. This expert keeps the frontier expert's target choice, paths and
replanning triggers (it is a :class:`~uav_lerobot.experts.frontier.FrontierExpert` with other
commands) and flies every step with one law (:func:`smooth_command`):

* yaw rate ``clip(yaw_gain * e, -1, 1)`` for the heading error ``e`` to the path's look-ahead
  point (to the target itself at the viewpoint); when the target lies almost behind
  (``|e| >= commit_angle``) it keeps turning the side it chose, taking the error the long way
  round, until the target is within ``commit_angle`` on that side, so a target near 180 deg never
  makes it alternate (:func:`committed_error`);
* forward speed ``max_forward * ramp * side * max(0, cos e) ** 2``: ``ramp`` goes from 0 at
  ``stop_margin`` to 1 at ``stop_margin + ramp_length`` of free depth line in the drone's lane,
  ``side`` from ``side_floor`` to 1 as the footprint's gap to the map's obstacles (OCCUPIED cells,
  and unseen ones where the body has not been) grows to ``side_ramp``.

No safety shield: no vetoes, no escapes, no initial spin. Only when no frontier is reachable does
it spin in place (as the frontier expert does) before falling back to smaller inflations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from uav_lerobot.experts.following import depth_line_speed_cap, heading_error
from uav_lerobot.experts.frontier import FrontierConfig, FrontierExpert, Sensors
from uav_lerobot.experts.targets import Plan, TargetConfig

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv


@dataclass(frozen=True)
class SmoothConfig:
    """Parameters of :class:`SmoothExpert` (radians, metres, normalised speeds)."""

    yaw_gain: float = 1.0  # normalised yaw rate per radian of heading error
    max_forward: float = 1.0
    commit_angle: float = 2.5  # beyond this error the turning side is kept, not re-chosen
    stop_margin: float = 0.15  # m of free lane ahead (beyond the body) where forward reaches 0
    ramp_length: float = 1.0  # m over which forward rises from 0 to its full value
    lane_margin: float = 0.05  # the lane ahead is the body's width plus this on each side
    side_ramp: float = 0.3  # m of footprint gap to the map's obstacles over which speed rises ...
    side_floor: float = 0.2  # ... from this share of it (never 0: it creeps along walls)
    #: Target choice, paths and replanning: the frontier expert's, without its initial spin and
    #: without the seeded gain jitter (a target is then a function of the map and the memory,
    #: not of the seed: BC fits such labels better on unseen flights).
    frontier: FrontierConfig = field(
        default_factory=lambda: FrontierConfig(
            initial_spin=False, targets=TargetConfig(gain_jitter=0.0)
        )
    )

    def __post_init__(self) -> None:
        if self.yaw_gain <= 0 or self.max_forward <= 0 or self.ramp_length <= 0:
            raise ValueError("yaw_gain, max_forward and ramp_length must be > 0")
        if not 0 < self.commit_angle <= math.pi:
            raise ValueError("commit_angle must be in (0, pi]")


def committed_error(error: float, side: float, commit_angle: float) -> tuple[float, float]:
    """The heading error to turn by and the side (+1 left, -1 right) to remember.

    Below ``commit_angle`` the error is ``error`` (wrapped, in ``[-pi, pi]``) and the side is its
    sign. At or beyond it the remembered ``side`` (0: none yet) is kept: an error on the other
    side is taken the long way round (``error + 2 pi * side``), so a target near 180 deg is
    turned towards on one side until it is in front.
    """
    if abs(error) < commit_angle or side == 0.0:
        return error, (1.0 if error >= 0.0 else -1.0)
    if error * side < 0.0:
        error += 2.0 * math.pi * side
    return error, side


def smooth_command(error: float, clearance: float, config: SmoothConfig) -> tuple[float, float]:
    """``(forward, yaw_rate)`` for a (committed) heading ``error`` (rad) and a clearance factor in
    [0, 1]: ``yaw = clip(yaw_gain * error, -1, 1)``,
    ``forward = max_forward * clearance * max(0, cos error) ** 2``."""
    yaw = float(np.clip(config.yaw_gain * error, -1.0, 1.0))
    forward = config.max_forward * clearance * max(0.0, math.cos(error)) ** 2
    return float(np.clip(forward, 0.0, 1.0)), yaw


class SmoothExpert(FrontierExpert):
    """Frontier exploration that turns while it moves (module docstring); ``kind`` ``smooth``.

    Deterministic for a given ``seed`` and env seed, like the frontier expert (the direction of
    its spins, when nothing is reachable, is drawn from ``seed``).
    """

    def __init__(self, seed: int | None = None, config: SmoothConfig | None = None) -> None:
        self.smooth = config if config is not None else SmoothConfig()
        super().__init__(mode="standard", seed=seed, config=self.smooth.frontier)
        self.kind = "smooth"
        self._side = 0.0

    def reset(self, env: ExploreEnv) -> None:
        """Forget the previous episode and the turning side."""
        super().reset(env)
        self._side = 0.0

    def _command(self, s: Sensors) -> tuple[float, float]:
        """The decided action itself: no guard, no escape moves."""
        return self._decide(s)

    def _follow(self, s: Sensors, plan: Plan) -> tuple[float, float]:
        """Towards the path's look-ahead point (narrower in narrow passages), smoothly."""
        follower = self.config.follower
        x, y, yaw = s.pose
        narrow = self._clearance_at(s) < follower.narrow_clearance
        lookahead = follower.narrow_lookahead if narrow else follower.lookahead
        tx, ty = plan.tracker.lookahead_point(x, y, lookahead)
        return self._turn_to(s, heading_error(x, y, yaw, tx, ty))

    def _turn_to(self, s: Sensors, error: float) -> tuple[float, float]:
        """:func:`smooth_command` for ``error``, committed to a side, with the clearance factor
        ``ramp * side`` of the module docstring."""
        cfg = self.smooth
        error, self._side = committed_error(error, self._side, cfg.commit_angle)
        hx, hy, _ = s.drone.half_size
        # The speed cap's law at unit speed is the ramp: 0 at stop_margin, 1 a ramp_length on.
        ramp = depth_line_speed_cap(
            s.depth,
            s.ranges,
            s.azimuths,
            hy,
            hx,
            cfg.lane_margin,
            cfg.stop_margin,
            cfg.ramp_length,
            1.0,
        )
        ep = self._ep
        points = ep.guard.nearby_obstacles(s.states, s.pose[0], s.pose[1])
        gap = ep.guard.clearance(points, *s.pose)
        side = min(1.0, max(cfg.side_floor, gap / cfg.side_ramp))
        return smooth_command(error, ramp * side, cfg)
