"""The ``uav_explore`` EnvConfig: ``lerobot-eval`` / ``lerobot-train --env.type=uav_explore``."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import gymnasium as gym
from gymnasium.vector import AutoresetMode
from lerobot.configs import PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.processor import PolicyProcessorPipeline, RenameObservationsProcessorStep

from lerobot_env_uav.features import env_features, env_features_map, observation_rename_map
from lerobot_env_uav.wrappers import ScheduleEntry, evaluation_schedule, make_sub_env
from uav_lerobot.envs import ENV_ID
from uav_lerobot.envs.observations import resolve_observation_keys
from uav_lerobot.envs.registration import TIME_LIMIT_S
from uav_lerobot.scenes.catalog import scene_list
from uav_lerobot.sim.spec import DEFAULT_CLOCK, HULLS, DroneSpec

#: The env's policy rate (Hz): sensors and actions at 4 Hz.
ENV_FPS = round(1.0 / DEFAULT_CLOCK.policy_dt)
CONTROLLERS = ("ideal", "quadrotor")
SPAWN_MODES = ("train", "eval")


@EnvConfig.register_subclass("uav_explore")
@dataclass
class UavExploreEnvConfig(EnvConfig):
    """LeRobot config of ``uav_lerobot/Explore-v0``.

    Args:
        scene: a scene name (``test_A``...), ``gen:<seed>``, a floor-plan path, or several,
            comma-separated (``spawn='train'``/index: one drawn per episode).
        observations: the observation set ``O1``..``O8`` (or ``all``); must equal (or contain)
            the evaluated policy's set.
        controller: ``ideal`` or ``quadrotor``.
        hull: the drone's collision hull, ``box`` or ``cylinder`` (``DroneSpec.hull``).
        spawn: ``train`` (random training spawn per episode), ``eval`` (episode ``e`` of an
            evaluation flies fixed start ``e mod n_starts``, scene-major over the scenes), or
            a fixed start index used for every episode.
        time_limit_s: episode time limit (s of sim time); ``episode_length`` steps at ``fps``.
        fps: the env's policy rate, 4 Hz (fixed by the simulator).
        render_mode: ``rgb_array`` (LeRobot renders every step for its eval videos).
        render_downscale: the top-down render frames are shrunk this many times per side
            (block average; 1 = full size, 2 px per 10 cm cell). ``lerobot-eval`` holds every
            frame of a rollout's first 10 episodes in memory until the batch ends (6000 frames
            per 1500 s episode, about 2.1 GB per rendered env on ``test_C`` at full size, twice
            that while it stacks them): the default 2 divides it by 4, 4 by 16.
    """

    scene: str = "test_A"
    observations: str = "O4"
    controller: str = "ideal"
    hull: str = "box"
    spawn: int | str = "train"
    time_limit_s: float = TIME_LIMIT_S
    fps: int = ENV_FPS
    render_mode: str = "rgb_array"
    render_downscale: int = 2
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.hull not in HULLS:
            raise ValueError(f"hull must be one of {HULLS}, got {self.hull!r}")
        if isinstance(self.spawn, str) and self.spawn not in SPAWN_MODES:
            raise ValueError(f"spawn must be 'train', 'eval' or a start index, got {self.spawn!r}")
        if isinstance(self.spawn, int) and self.spawn < 0:
            raise ValueError(f"spawn start index must be >= 0, got {self.spawn}")
        if not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be > 0, got {self.time_limit_s}")
        if self.fps != ENV_FPS:
            raise ValueError(f"fps is fixed at the env's policy rate {ENV_FPS}, got {self.fps}")
        if self.render_mode != "rgb_array":
            raise ValueError(f"render_mode must be 'rgb_array', got {self.render_mode!r}")
        if self.render_downscale < 1:
            raise ValueError(f"render_downscale must be >= 1, got {self.render_downscale}")
        keys = self.observation_keys
        self.features = env_features(keys)
        self.features_map = env_features_map(keys)

    @property
    def observation_keys(self) -> tuple[str, ...]:
        """The env observation keys of ``observations``."""
        return resolve_observation_keys(self.observations)

    @property
    def scenes(self) -> tuple[str, ...]:
        """The scene names of ``scene``."""
        return tuple(scene_list(self.scene))

    @property
    def episode_length(self) -> int:
        """Steps in ``time_limit_s`` (the ``TimeLimit`` and the env truncate on the same step)."""
        return math.ceil(self.time_limit_s * self.fps - 1e-9)

    @property
    def package_name(self) -> str:
        """The package whose import registers the gym id."""
        return "uav_lerobot"

    @property
    def gym_id(self) -> str:
        """``uav_lerobot/Explore-v0``."""
        return ENV_ID

    @property
    def gym_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``gym.make(gym_id, ...)``."""
        return {
            "scene": self.scene,
            "observations": self.observations,
            "controller": self.controller,
            "drone": DroneSpec(hull=self.hull),
            "spawn": self.spawn if isinstance(self.spawn, int) else "train",
            "time_limit_s": self.time_limit_s,
            "render_mode": self.render_mode,
            "max_episode_steps": self.episode_length,
        }

    def evaluation_schedule(self) -> tuple[ScheduleEntry, ...]:
        """The (scene, start) cycle of ``spawn='eval'``; empty for the other spawn modes."""
        return evaluation_schedule(self.scenes) if self.spawn == "eval" else ()

    def create_envs(
        self, n_envs: int, use_async_envs: bool = False
    ) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        """``{"uav_explore": {0: VectorEnv}}`` of ``n_envs`` sub-envs (SAME_STEP autoreset), each
        knowing its index for the ``spawn='eval'`` cycle and frozen between LeRobot rollouts."""
        schedule = self.evaluation_schedule()
        fns = [
            partial(
                make_sub_env,
                self.gym_id,
                self.gym_kwargs,
                schedule,
                i,
                n_envs,
                render_downscale=self.render_downscale,
            )
            for i in range(n_envs)
        ]
        if use_async_envs and n_envs > 1:
            vec: gym.vector.VectorEnv = gym.vector.AsyncVectorEnv(
                fns, autoreset_mode=AutoresetMode.SAME_STEP, context="forkserver"
            )
        else:
            vec = gym.vector.SyncVectorEnv(fns, autoreset_mode=AutoresetMode.SAME_STEP)
        return {self.type: {0: vec}}

    def get_env_processors(self) -> tuple[PolicyProcessorPipeline, PolicyProcessorPipeline]:
        """(pre, post) processors: the pre one renames ``observation.depth`` / ``.semantic`` to
        the dataset keys ``observation.images.depth`` / ``.semantic``; the post one is identity."""
        rename = RenameObservationsProcessorStep(
            rename_map=observation_rename_map(self.observation_keys)
        )
        return PolicyProcessorPipeline(steps=[rename]), PolicyProcessorPipeline(steps=[])
