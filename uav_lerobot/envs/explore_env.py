"""The exploration env ``uav_lerobot/Explore-v0``: a drone mapping an unknown office floor.

One step is one policy step (0.25 s = 25 physics substeps). The drone flies at a constant
height with actions ``(forward in [0, 1], yaw rate in [-1, 1])``; after each step the forward
camera's centre line (64 rays) updates the world occupancy grid, from which the egocentric map
and the coverage are computed. Full 48x64 images are ray-cast only when the observation set
asks for them.
"""

from __future__ import annotations

from collections.abc import Generator, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from uav_lerobot.envs.observations import (
    ANGULAR_VELOCITY,
    DEPTH,
    DEPTH_LINE,
    FRONTIER_GUIDE,
    IMAGE_KEYS,
    LINEAR_VELOCITY,
    MAP_SIZE,
    OCCUPANCY,
    SEMANTIC,
    SEMANTIC_LINE,
    observation_space,
    resolve_observation_keys,
)
from uav_lerobot.envs.registration import TIME_LIMIT_S
from uav_lerobot.envs.render import TopDownRenderer
from uav_lerobot.envs.rewards import RewardWeights, is_idle, reward_terms
from uav_lerobot.envs.scene_runtime import SceneRuntime, scene_runtime_factory
from uav_lerobot.scenes.catalog import scene_list
from uav_lerobot.sim.spec import DEFAULT_CAMERA, DEFAULT_CLOCK, DroneSpec

SpawnSpec = str | int | tuple[float, float, float]


@dataclass
class EpisodeState:
    """What the env tracks over one episode."""

    steps: int = 0
    current_room: int = -1
    rooms_seen: set[int] = field(default_factory=set)
    collided: bool = False
    goal_reached: bool = False  # the coverage has reached the success threshold

    @property
    def rooms_entered(self) -> int:
        """Spaces visited so far, the spawn room included."""
        return len(self.rooms_seen)


class ExploreEnv(gym.Env):
    """Gymnasium env for UAV indoor exploration (see the module docstring).

    Args:
        scene: a catalog name (``train_1`` ... ``test_C``, ``tiny``), ``gen:<seed>``,
            ``gen:<family>:<seed>``, a path to a floor-plan YAML, or several of them (a list or a
            comma-separated string, where ``gen:[<family>:]<first>-<last>`` names a range of
            floors; each reset picks one uniformly at random).
        observations: ``"O1"``..``"O8"`` (default ``"O4"``), ``"all"``, or a list of keys.
        controller: ``"ideal"`` (kinematic, the thesis's) or ``"quadrotor"`` (dynamic).
        spawn: ``"train"`` (random room, random yaw), an evaluation start index, or ``(x, y, yaw)``.
            ``reset(options={"spawn": ...})`` overrides it for one episode.
        drone: the airframe and its action scaling (max speeds); default the 3DR Iris at 1 m/s
            and 1 rad/s.
        reward_weights: the reward's weights and the success goal (thesis defaults; its
            ``continue_past_goal`` flies on past the goal until a collision or the time limit).
        time_limit_s: truncation time (s of sim time; default
            :data:`~uav_lerobot.envs.registration.TIME_LIMIT_S`).
        depth_noise_std: Gaussian noise (m) added to depth readings; 0 (off) by default.
        render_mode: ``"rgb_array"`` for :meth:`render`.
        seed: seeds the env's random generator (like ``reset(seed=...)`` on the first reset).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scene: str | Sequence[str] = "train_1",
        observations: str | Sequence[str] = "O4",
        controller: str = "ideal",
        spawn: SpawnSpec = "train",
        drone: DroneSpec | None = None,
        reward_weights: RewardWeights | dict[str, float] | None = None,
        time_limit_s: float = TIME_LIMIT_S,
        depth_noise_std: float = 0.0,
        render_mode: str | None = None,
        seed: int | None = None,
    ) -> None:
        super().__init__()
        self.scene_names = scene_list(scene)
        if not self.scene_names:
            raise ValueError("scene must name at least one scene")
        if controller not in ("ideal", "quadrotor"):
            raise ValueError(f"controller must be 'ideal' or 'quadrotor', got {controller!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if depth_noise_std < 0:
            raise ValueError(f"depth_noise_std must be >= 0, got {depth_noise_std}")
        self.observation_keys = resolve_observation_keys(observations)
        self.controller = controller
        self.spawn = spawn
        self.drone = drone or DroneSpec()
        if isinstance(reward_weights, dict):
            reward_weights = RewardWeights(**reward_weights)
        self.reward_weights = reward_weights or RewardWeights()
        self.time_limit_s = float(time_limit_s)
        self.depth_noise_std = float(depth_noise_std)
        self.render_mode = render_mode
        self.clock = DEFAULT_CLOCK
        self.camera_spec = DEFAULT_CAMERA
        self._needs_image = bool(IMAGE_KEYS.intersection(self.observation_keys))

        self.observation_space = observation_space(self.observation_keys, self.camera_spec)
        self.action_space = spaces.Box(
            np.array([0.0, -1.0], np.float32), np.array([1.0, 1.0], np.float32), dtype=np.float32
        )
        self._make_runtime = scene_runtime_factory(self.drone, self.controller, self.camera_spec)
        self._runtimes: dict[str, SceneRuntime] = {}
        self._rt: SceneRuntime | None = None
        self._episode = EpisodeState()
        self._trajectory: list[tuple[float, float]] = []
        self._renderer: TopDownRenderer | None = None
        self._last_scan = None
        self._last_image: tuple[np.ndarray, np.ndarray] | None = None
        self._pose: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(seed)

    @property
    def step_draws_random(self) -> bool:
        """Whether ``step()`` draws from ``np_random`` (sensor noise). When it does not, an
        unseeded ``reset()``'s draws are fixed as soon as the previous reset is done, so the
        next episode's start can be computed ahead (the batched vector env does)."""
        return self.depth_noise_std > 0.0

    # ------------------------------------------------------------------ helpers
    def _runtime(self, name: str) -> SceneRuntime:
        rt = self._runtimes.get(name)
        if rt is None:
            rt = self._make_runtime(name)
            self._runtimes[name] = rt
        return rt

    @property
    def runtime(self) -> SceneRuntime:
        """The current scene's simulator, camera and grid (after the first reset)."""
        if self._rt is None:
            raise RuntimeError("call reset() first")
        return self._rt

    def _sense(self) -> None:
        """Cast the camera at the current pose and fold the centre line into the grid."""
        rt = self.runtime
        self._pose = rt.world.pose
        x, y, z, yaw = self._pose
        scan = rt.camera.cast_line(rt.world.data, x, y, z, yaw)
        self._last_scan = scan
        if self._needs_image:
            self._last_image = rt.camera.cast_image(rt.world.data, x, y, z, yaw)
        self._new_cells = rt.grid.integrate_rays(
            x, y, yaw + rt.camera.line_azimuths, scan.ranges, scan.hit, self.camera_spec.max_range
        )

    def _noisy(self, depth: np.ndarray) -> np.ndarray:
        if self.depth_noise_std == 0.0:
            return depth
        noise = self.np_random.normal(0.0, self.depth_noise_std, depth.shape).astype(np.float32)
        return np.clip(depth + noise, 0.0, self.camera_spec.max_range)

    def _observation(self) -> dict[str, np.ndarray]:
        rt = self.runtime
        x, y, _, yaw = self._pose
        scan = self._last_scan
        obs: dict[str, np.ndarray] = {}
        for key in self.observation_keys:
            if key == OCCUPANCY:
                obs[key] = rt.mapper.crop(rt.grid.states, x, y, yaw)
            elif key == DEPTH_LINE:
                obs[key] = self._noisy(scan.depth)  # fresh array every scan
            elif key == SEMANTIC_LINE:
                obs[key] = scan.semantic
            elif key == DEPTH:
                obs[key] = self._noisy(self._last_image[0].copy())
            elif key == SEMANTIC:
                obs[key] = self._last_image[1].copy()
            elif key == LINEAR_VELOCITY:
                obs[key] = np.asarray(rt.world.linear_velocity, np.float32)
            elif key == ANGULAR_VELOCITY:
                obs[key] = np.asarray(rt.world.angular_velocity, np.float32)
            elif key == FRONTIER_GUIDE:
                obs[key] = rt.guide(rt.grid.states, x, y, yaw)
        return obs

    def _info(self, terms: dict[str, float] | None = None) -> dict[str, Any]:
        rt = self.runtime
        coverage = rt.grid.coverage
        info: dict[str, Any] = {
            "scene": rt.name,
            "coverage": coverage,
            "collided": self._episode.collided,
            "rooms_entered": self._episode.rooms_entered,
            "time_s": self.elapsed_s,
            "is_success": self._episode.goal_reached
            or coverage >= self.reward_weights.success_coverage,
            "new_cells": self._new_cells,
            "pose": np.array(self._pose, np.float32),
        }
        for name, value in (terms or {}).items():
            info[f"reward_{name}"] = value
        return info

    def _resolve_spawn(self, spawn: SpawnSpec) -> tuple[float, float, float]:
        rt = self.runtime
        if isinstance(spawn, str):
            if spawn != "train":
                raise ValueError(
                    f"spawn must be 'train', a start index or (x, y, yaw); got {spawn!r}"
                )
            return rt.sample_training_spawn(self.np_random)
        if isinstance(spawn, int | np.integer):
            return rt.evaluation_start(int(spawn))
        x, y, yaw = spawn
        return (float(x), float(y), float(yaw))

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """Start an episode: pick a scene, place the drone, clear the map, take a first scan.

        ``options`` may hold ``scene`` (one of the env's scenes or any scene name) and ``spawn``.
        """
        stages = self.reset_in_stages(seed=seed, options=options)
        while True:
            try:
                next(stages)
            except StopIteration as done:
                return done.value

    def reset_in_stages(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> Generator[None, None, tuple[dict[str, np.ndarray], dict[str, Any]]]:
        """:meth:`reset` as a generator that pauses between its costly parts (placing the
        drone ~0.13 ms, the first scan ~0.2 ms, the first observation ~0.07 ms here) and
        returns reset's result, so a caller can do other work in between (the vector env's
        spare resets, :class:`uav_lerobot.envs.vector.EnvGroup`). Exhaust it before using the
        env again."""
        super().reset(seed=seed)
        options = options or {}
        name = options.get("scene")
        if name is None:
            name = self.scene_names[int(self.np_random.integers(len(self.scene_names)))]
        self._rt = self._runtime(str(name))
        rt = self._rt
        x, y, yaw = self._resolve_spawn(options.get("spawn", self.spawn))
        rt.world.reset(x, y, yaw)
        rt.grid.reset()
        room = rt.room_index(x, y)
        self._episode = EpisodeState(current_room=room, rooms_seen={room} if room >= 0 else set())
        self._trajectory = [(x, y)]
        yield
        self._sense()
        self._new_cells = 0  # the first scan is free: it earns no reward
        yield
        return self._observation(), self._info()

    def step(
        self, action: np.ndarray
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        """Fly one policy step, sense, update the map, score it."""
        rt = self.runtime
        forward = min(max(float(action[0]), 0.0), 1.0)
        yaw_rate = min(max(float(action[1]), -1.0), 1.0)
        collided = rt.world.step(forward, yaw_rate)
        ep = self._episode
        ep.steps += 1
        ep.collided = ep.collided or collided
        self._sense()
        x, y, _, _ = self._pose
        self._trajectory.append((x, y))
        room = rt.room_index(x, y, hint=ep.current_room)
        new_room = room >= 0 and room not in ep.rooms_seen
        if room >= 0:
            ep.rooms_seen.add(room)
            ep.current_room = room
        w = self.reward_weights
        reached_goal = not ep.goal_reached and rt.grid.coverage >= w.success_coverage
        ep.goal_reached = ep.goal_reached or reached_goal
        terms = reward_terms(
            w,
            self._new_cells,
            collided,
            reached_goal,
            new_room,
            is_idle(forward, yaw_rate, w.idle_threshold),
        )
        reward = float(sum(terms.values()))
        terminated = collided or (ep.goal_reached and not w.continue_past_goal)
        truncated = (not terminated) and ep.steps * self.clock.policy_dt >= self.time_limit_s - 1e-9
        info = self._info(terms)
        return self._observation(), reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """Top-down HxWx3 uint8 view: the occupancy grid, the trajectory and the drone."""
        if self.render_mode != "rgb_array":
            return None
        rt = self.runtime
        if self._renderer is None or self._renderer.spec != rt.grid.spec:
            self._renderer = TopDownRenderer(rt.grid.spec)
        x, y, _, yaw = rt.world.pose
        return self._renderer.render(rt.grid.states, self._trajectory, (x, y, yaw), self.drone)

    @property
    def elapsed_s(self) -> float:
        """Sim time since the last reset (s)."""
        return self._episode.steps * self.clock.policy_dt

    @property
    def map_size(self) -> int:
        """Side of the egocentric map in cells."""
        return MAP_SIZE

    # Exposed for experts, recorders and playback (privileged information).
    @property
    def last_line_scan(self):
        """The latest centre-line scan (depth, semantic, ranges, hit)."""
        return self._last_scan

    @property
    def trajectory(self) -> list[tuple[float, float]]:
        """Drone positions since the reset."""
        return self._trajectory

    def camera_image(self) -> tuple[np.ndarray, np.ndarray]:
        """Depth and semantic 48x64 images at the current pose (cast on demand)."""
        rt = self.runtime
        if self._needs_image and self._last_image is not None:
            return self._last_image
        x, y, z, yaw = rt.world.pose
        return rt.camera.cast_image(rt.world.data, x, y, z, yaw)
