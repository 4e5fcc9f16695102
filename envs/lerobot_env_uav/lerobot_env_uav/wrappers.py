"""Sub-env construction for LeRobot's vector envs: task text, evaluation-start cycle, freeze,
downscaled render frames.

LeRobot's ``rollout`` resets all sub-envs of a vector env together (with
``options={NEW_ROLLOUT_OPTION: True}``), so ``lerobot-eval`` episode ``e`` is episode
``e // num_envs`` of sub-env ``e % num_envs``. :class:`EvaluationStartCycle` gives that episode
the schedule entry ``e % len(schedule)``: ``lerobot-eval --eval.n_episodes=60`` on a test scene
flies each of its 60 fixed starts once, in index order.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from lerobot.envs.utils import FreezeAfterEpisodeEnd

import uav_lerobot  # noqa: F401  (registers the gym id, also in vector-env worker processes)
from uav_lerobot.data.recorder import DEFAULT_TASK
from uav_lerobot.scenes.catalog import load_scene

#: One evaluation episode: (scene name, fixed start index).
ScheduleEntry = tuple[str, int]


def evaluation_schedule(scenes: Sequence[str]) -> tuple[ScheduleEntry, ...]:
    """Every fixed evaluation start of every scene, scene-major: ``(scene, 0), (scene, 1), ...``.

    Raises ``ValueError`` for a scene without fixed starts."""
    schedule: list[ScheduleEntry] = []
    for name in dict.fromkeys(scenes):
        plan = load_scene(name)
        if plan.evaluation_starts is None:
            raise ValueError(f"scene '{name}' has no fixed evaluation starts: use spawn='train'")
        schedule += [(name, i) for i in range(len(plan.evaluation_starts.poses()))]
    return tuple(schedule)


class TaskText(gym.Wrapper):
    """Expose ``task`` and ``task_description`` (the datasets' task text), which LeRobot's
    ``rollout`` reads from every sub-env. A missing attribute is not harmless: queried through
    ``AsyncVectorEnv.call``/``get_attr`` it kills the worker process."""

    def __init__(self, env: gym.Env, task: str = DEFAULT_TASK) -> None:
        super().__init__(env)
        self.task = task
        self.task_description = task


class EvaluationStartCycle(gym.Wrapper):
    """Start episode ``n`` of sub-env ``env_index`` (of ``num_envs``) at
    ``schedule[(env_index + n * num_envs) % len(schedule)]`` via ``reset(options=...)``.

    Every reset that reaches this wrapper counts as a new episode; wrapped in
    :class:`FreezeAfterEpisodeEnd`, gymnasium's autoresets of finished sub-envs never do.
    ``episode_start`` is the current episode's ``(scene, start index)``.
    """

    def __init__(
        self, env: gym.Env, schedule: Sequence[ScheduleEntry], env_index: int, num_envs: int
    ) -> None:
        super().__init__(env)
        if not schedule:
            raise ValueError("the evaluation schedule is empty")
        if not 0 <= env_index < num_envs:
            raise ValueError(f"env_index must be in [0, {num_envs}), got {env_index}")
        self.schedule = tuple(schedule)
        self.env_index = env_index
        self.num_envs = num_envs
        self.episodes = 0
        self.episode_start: ScheduleEntry | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset into the next scheduled (scene, start)."""
        slot = (self.env_index + self.episodes * self.num_envs) % len(self.schedule)
        self.episodes += 1
        self.episode_start = self.schedule[slot]
        scene, start = self.episode_start
        return self.env.reset(
            seed=seed, options={**(options or {}), "scene": scene, "spawn": start}
        )


def downscale_frame(frame: np.ndarray, factor: int) -> np.ndarray:
    """``frame`` (H, W, C) uint8 shrunk ``factor`` times per side by block averaging (rounded),
    so one-pixel trajectory lines blend in instead of vanishing; edge rows/columns that do not
    fill a block are dropped. ``factor=1`` returns the frame unchanged."""
    if factor < 1:
        raise ValueError(f"the render downscale factor must be >= 1, got {factor}")
    if factor == 1:
        return frame
    h, w = frame.shape[0] // factor, frame.shape[1] // factor
    if h == 0 or w == 0:
        raise ValueError(f"a {frame.shape[:2]} frame is smaller than the downscale factor {factor}")
    blocks = frame[: h * factor, : w * factor].reshape(h, factor, w, factor, -1)
    total = blocks.sum(axis=(1, 3), dtype=np.uint32)
    area = factor * factor
    return ((total + area // 2) // area).astype(np.uint8)


class DownscaledRender(gym.Wrapper):
    """``render()`` returns the env's top-down frame shrunk ``factor`` times per side
    (:func:`downscale_frame`). ``lerobot-eval`` keeps every rendered frame of a rollout in memory
    for its videos: a 1500 s episode is 6000 frames, so this divides that memory by
    ``factor**2``."""

    def __init__(self, env: gym.Env, factor: int) -> None:
        super().__init__(env)
        if factor < 1:
            raise ValueError(f"the render downscale factor must be >= 1, got {factor}")
        self.factor = factor

    def render(self) -> Any:
        """The wrapped env's frame, downscaled (``None`` passes through)."""
        frame = self.env.render()
        return None if frame is None else downscale_frame(frame, self.factor)


def make_sub_env(
    gym_id: str,
    gym_kwargs: dict[str, Any],
    schedule: Sequence[ScheduleEntry],
    env_index: int,
    num_envs: int,
    render_downscale: int = 1,
) -> gym.Env:
    """One sub-env: ``gym.make(gym_id, **gym_kwargs)`` (with its ``TimeLimit``), its render
    frames downscaled ``render_downscale`` times per side, cycling through ``schedule`` when it
    is not empty, with the task text, frozen after each episode until LeRobot's next rollout."""
    env = gym.make(gym_id, disable_env_checker=True, **gym_kwargs)
    if render_downscale != 1:
        env = DownscaledRender(env, render_downscale)
    if schedule:
        env = EvaluationStartCycle(env, schedule, env_index, num_envs)
    return FreezeAfterEpisodeEnd(TaskText(env))
