"""The pilot protocol shared by scripted experts and human teleoperation.

The recorder (``uav-record``) drives every pilot the same way::

    while pilot.wait_for_start():          # teleop: until the start key; scripted: at once
        obs, info = env.reset(...)
        pilot.reset(env)
        while True:
            action = pilot.act(env, obs)   # recorded: pilot.label if it has one (DAgger)
            obs, reward, terminated, truncated, info = env.step(action)
            control = pilot.control()      # teleop keys; scripted pilots: CONTINUE
            ...                            # SAVE / DISCARD end the episode early; QUIT stops
    pilot.close()
"""

from __future__ import annotations

from enum import Enum
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv


class EpisodeControl(Enum):
    """What the pilot asks the recorder to do after a step."""

    CONTINUE = "continue"
    SAVE = "save"  # end the episode now and keep it
    DISCARD = "discard"  # end the episode now and drop it
    QUIT = "quit"  # drop the unfinished episode and stop recording


class Pilot(Protocol):
    """Anything that flies the drone: returns ``(forward, yaw_rate)`` actions."""

    #: Expert kind written into each episode's provenance (``frontier``, ``gamepad``...).
    kind: str
    #: Whether the recorder paces the simulation to real time (human pilots).
    realtime: bool

    def wait_for_start(self) -> bool:
        """Block until the next episode may start; False means stop recording."""
        ...

    def reset(self, env: ExploreEnv) -> None:
        """Prepare for a new episode on ``env`` (already reset)."""
        ...

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The action for the current observation, float32 ``(forward, yaw_rate)``."""
        ...

    def control(self) -> EpisodeControl:
        """Episode control requested since the last step."""
        ...

    def close(self) -> None:
        """Release windows and devices."""
        ...


class ScriptedPilot:
    """Base for scripted pilots: start at once, never interrupt, nothing to close."""

    kind = "scripted"
    realtime = False

    def wait_for_start(self) -> bool:
        """Scripted pilots are always ready."""
        return True

    def reset(self, env: ExploreEnv) -> None:
        """Nothing to prepare by default."""

    def control(self) -> EpisodeControl:
        """Scripted pilots never interrupt an episode."""
        return EpisodeControl.CONTINUE

    def close(self) -> None:
        """Nothing to release."""
