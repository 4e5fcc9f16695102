"""DAgger data collection: a learner flies, an expert labels every state it visits.

Behaviour cloning only ever sees the expert's own states, so a cloned policy that drifts a
little (towards a wall, into a corner the expert never entered) meets states it has no data
for, and its errors compound. DAgger (Ross et al., 2011) fixes this by letting the learner fly
and recording, for each state it reaches, what the expert would do there; BC on the aggregated
data then learns the corrections.

:class:`DAggerPilot` is a :class:`~uav_lerobot.experts.base.Pilot` for ``uav-record``: at each
step it asks the expert (which keeps planning from the map the flight builds, whatever flies)
and the learner, executes the expert's action with probability ``beta`` and the learner's
otherwise, and exposes the expert's as :attr:`label`, the action the recorder stores.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from uav_lerobot.experts.base import EpisodeControl

if TYPE_CHECKING:
    from uav_lerobot.envs.explore_env import ExploreEnv
    from uav_lerobot.experts.base import Pilot


class DAggerPilot:
    """Fly ``learner`` (``expert`` with probability ``beta`` per step); label with ``expert``.

    Args:
        expert: the labelling pilot (a scripted expert: it must act from any state).
        learner: the pilot being corrected, e.g. a :class:`CheckpointPilot`.
        beta: probability that a step executes the expert's action (0: the learner always flies).
        seed: seeds the per-step choice.
    """

    realtime = False

    def __init__(self, expert: Pilot, learner: Pilot, beta: float, seed: int | None = None):
        if not 0.0 <= beta <= 1.0:
            raise ValueError(f"beta must be in [0, 1], got {beta}")
        if expert.realtime:
            raise ValueError("DAgger needs a scripted expert to label states, not a human pilot")
        self.expert = expert
        self.learner = learner
        self.beta = beta
        self.kind = f"dagger_{expert.kind}"
        self._rng = np.random.default_rng(seed)
        #: The expert's action for the last :meth:`act` (what the recorder stores).
        self.label: np.ndarray | None = None
        #: Steps of this episode the learner's action was executed.
        self.learner_steps = 0

    def wait_for_start(self) -> bool:
        """Both pilots are scripted: always ready."""
        return True

    def reset(self, env: ExploreEnv) -> None:
        """Reset both pilots for a new episode."""
        self.expert.reset(env)
        self.learner.reset(env)
        self.label = None
        self.learner_steps = 0

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The executed action; the expert's for the same state is left in :attr:`label`."""
        self.label = np.asarray(self.expert.act(env, obs), dtype=np.float32)
        learned = np.asarray(self.learner.act(env, obs), dtype=np.float32)
        if self._rng.random() < self.beta:
            return self.label
        self.learner_steps += 1
        return learned

    def control(self) -> EpisodeControl:
        """Never interrupts an episode."""
        return EpisodeControl.CONTINUE

    def close(self) -> None:
        """Close the expert; the learner belongs to the caller (it flies every episode)."""
        self.expert.close()
