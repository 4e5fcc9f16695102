"""The ``uav_explore`` LeRobot env plugin: config, features, factory and observation path."""

from __future__ import annotations

from dataclasses import dataclass

import draccus
import gymnasium as gym
import numpy as np
import pytest
import torch
from lerobot.envs.configs import EnvConfig
from lerobot.envs.factory import make_env, make_env_config, make_env_pre_post_processors
from lerobot.envs.utils import NEW_ROLLOUT_OPTION, env_to_policy_features, preprocess_observation
from lerobot.utils.feature_utils import dataset_to_policy_features
from lerobot_env_uav import UavExploreEnvConfig
from lerobot_env_uav.wrappers import evaluation_schedule

from uav_lerobot.data.features import ACTION_KEY, OBSERVATION_FEATURES, dataset_features
from uav_lerobot.data.recorder import DEFAULT_TASK
from uav_lerobot.envs import ENV_ID, MAX_EPISODE_STEPS, OBSERVATION_SETS, resolve_observation_keys
from uav_lerobot.sim.spec import DroneSpec

SETS = sorted(OBSERVATION_SETS)
#: Batched shape (2 envs) of each dataset key as the policy receives it from the env.
ENV_SHAPES = {
    "observation.occupancy": (2, 64, 64),
    "observation.depth_line": (2, 64),
    "observation.semantic_line": (2, 64),
    "observation.images.depth": (2, 48, 64),
    "observation.images.semantic": (2, 48, 64),
    "observation.linear_velocity": (2, 3),
    "observation.angular_velocity": (2, 3),
    "observation.frontier_guide": (2, 3),
}


def _vec(cfg: UavExploreEnvConfig, n_envs: int = 2) -> gym.vector.VectorEnv:
    envs = make_env(cfg, n_envs=n_envs)
    assert list(envs) == ["uav_explore"] and list(envs["uav_explore"]) == [0]
    return envs["uav_explore"][0]


def _new_rollout(vec: gym.vector.VectorEnv, seed: int = 0) -> dict[str, np.ndarray]:
    obs, _ = vec.reset(
        seed=[seed + i for i in range(vec.num_envs)], options={NEW_ROLLOUT_OPTION: True}
    )
    return obs


def _start_xy(vec: gym.vector.SyncVectorEnv, i: int) -> tuple[float, float]:
    return vec.envs[i].unwrapped.trajectory[0]


def test_registered_type_and_defaults() -> None:
    assert EnvConfig.get_choice_class("uav_explore") is UavExploreEnvConfig
    cfg = make_env_config("uav_explore")
    assert cfg.type == "uav_explore"
    assert (cfg.scene, cfg.observations, cfg.controller, cfg.spawn) == (
        "test_A",
        "O4",
        "ideal",
        "train",
    )
    assert (cfg.fps, cfg.render_mode, cfg.time_limit_s) == (4, "rgb_array", 1500.0)
    assert cfg.episode_length == MAX_EPISODE_STEPS == 6000
    assert (cfg.gym_id, cfg.package_name) == (ENV_ID, "uav_lerobot")
    assert cfg.gym_kwargs == {
        "scene": "test_A",
        "observations": "O4",
        "controller": "ideal",
        "drone": DroneSpec(hull="box"),
        "spawn": "train",
        "time_limit_s": 1500.0,
        "render_mode": "rgb_array",
        "max_episode_steps": 6000,
    }


@pytest.mark.parametrize("name", SETS)
def test_features_match_the_dataset_schema(name: str) -> None:
    cfg = UavExploreEnvConfig(observations=name)
    keys = OBSERVATION_SETS[name]
    assert list(cfg.features) == [*keys, "action"]
    assert cfg.features_map == {**{k: OBSERVATION_FEATURES[k] for k in keys}, "action": "action"}
    dataset_keys = [OBSERVATION_FEATURES[k] for k in keys] + [ACTION_KEY]
    schema = dataset_features()
    expected = dataset_to_policy_features({k: schema[k] for k in dataset_keys})
    assert env_to_policy_features(cfg) == expected


@dataclass
class _Cli:
    env: EnvConfig


@pytest.mark.parametrize(("arg", "spawn"), [("5", 5), ("eval", "eval"), ("train", "train")])
def test_cli_parses_spawn(arg: str, spawn: int | str) -> None:
    cli = draccus.parse(
        _Cli, args=["--env.type=uav_explore", f"--env.spawn={arg}", "--env.scene=tiny"]
    )
    assert isinstance(cli.env, UavExploreEnvConfig)
    assert cli.env.spawn == spawn and cli.env.scene == "tiny"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"spawn": "random"}, "spawn"),
        ({"spawn": -1}, "start index"),
        ({"controller": "rocket"}, "controller"),
        ({"hull": "sphere"}, "hull must be one of"),
        ({"observations": "O9"}, "observation set"),
        ({"fps": 30}, "fps"),
        ({"time_limit_s": 0.0}, "time_limit_s"),
        ({"render_mode": "human"}, "render_mode"),
    ],
)
def test_invalid_configs_are_rejected(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        UavExploreEnvConfig(**kwargs)


@pytest.mark.parametrize(("time_limit_s", "steps"), [(10.0, 40), (2.6, 11), (0.25, 1)])
def test_episode_length_matches_the_env_time_limit(time_limit_s: float, steps: int) -> None:
    cfg = UavExploreEnvConfig(scene="tiny", time_limit_s=time_limit_s)
    assert cfg.episode_length == steps
    vec = _vec(cfg, n_envs=1)
    try:
        assert vec.call("_max_episode_steps") == (steps,)
        _new_rollout(vec)
        sub = vec.envs[0]
        for step in range(1, steps + 1):  # hover: rotate in place, never collide
            _, _, terminated, truncated, _ = sub.step(np.array([0.0, 0.2], np.float32))
            assert not terminated
            assert truncated == (step == steps)
        assert sub.unwrapped.elapsed_s >= time_limit_s - 1e-9
    finally:
        vec.close()


def test_make_env_builds_a_same_step_vector_env_that_renders() -> None:
    vec = _vec(UavExploreEnvConfig(scene="tiny", time_limit_s=1.0))
    try:
        assert isinstance(vec, gym.vector.SyncVectorEnv) and vec.num_envs == 2
        assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
        assert vec.metadata["render_fps"] == 4
        _new_rollout(vec)
        frame = vec.envs[0].render()
        assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
        _, _, _, _, info = vec.step(np.array([[0.5, 0.0], [0.5, 0.3]], np.float32))
        assert info["is_success"].dtype == np.bool_ and "coverage" in info
        # rollout() queries these; a missing one would kill an AsyncVectorEnv worker
        assert vec.call("task_description") == vec.call("task") == (DEFAULT_TASK, DEFAULT_TASK)
    finally:
        vec.close()


@pytest.mark.parametrize("name", [*SETS, "all"])
def test_observations_reach_the_policy_under_the_dataset_keys(name: str) -> None:
    cfg = UavExploreEnvConfig(scene="tiny", observations=name)
    env_pre, _ = make_env_pre_post_processors(cfg, policy_cfg=None)
    vec = _vec(cfg)
    try:
        obs = _new_rollout(vec)
        for step_obs in (obs, vec.step(np.array([[0.5, 0.0], [0.3, -0.5]], np.float32))[0]):
            batch = preprocess_observation(step_obs)
            batch["task"] = [""] * vec.num_envs
            batch = env_pre(batch)
            got = {k: v for k, v in batch.items() if k.startswith("observation.")}
            expected = {OBSERVATION_FEATURES[k] for k in resolve_observation_keys(name)}
            assert set(got) == expected
            for key, value in got.items():
                assert isinstance(value, torch.Tensor) and value.dtype == torch.float32, key
                assert tuple(value.shape) == ENV_SHAPES[key], key
            if "observation.occupancy" in got:  # class ids, not normalised colours
                ids = got["observation.occupancy"]
                assert torch.equal(ids, ids.round()) and ids.max() <= 3
    finally:
        vec.close()


def test_eval_spawn_cycles_the_fixed_starts_across_envs_and_rollouts() -> None:
    cfg = UavExploreEnvConfig(scene="tiny", spawn="eval", time_limit_s=0.5)
    schedule = cfg.evaluation_schedule()
    assert schedule == tuple(("tiny", i) for i in range(8))
    vec = _vec(cfg, n_envs=3)
    try:
        for rollout in range(4):  # 12 episodes: starts 0..7, then 0..3 again
            _new_rollout(vec, seed=rollout)
            for i in range(3):
                episode = rollout * 3 + i
                assert vec.envs[i].get_wrapper_attr("episode_start") == ("tiny", episode % 8)
                start = vec.envs[i].unwrapped.runtime.evaluation_start(episode % 8)
                assert _start_xy(vec, i) == pytest.approx(start[:2])
            for _ in range(4):  # past the 2-step limit: autoresets must not consume starts
                vec.step(np.zeros((3, 2), np.float32))
    finally:
        vec.close()


def test_finished_sub_envs_stay_frozen_until_the_next_rollout() -> None:
    vec = _vec(UavExploreEnvConfig(scene="tiny", spawn=3, time_limit_s=0.5), n_envs=1)
    try:
        _new_rollout(vec)
        start = _start_xy(vec, 0)
        dones = [bool(vec.step(np.array([[0.6, 0.4]], np.float32))[3][0]) for _ in range(4)]
        assert dones == [False, True, True, True]
        assert vec.envs[0].unwrapped.elapsed_s == 0.5  # no step after the episode ended
        _new_rollout(vec, seed=7)
        assert vec.envs[0].unwrapped.elapsed_s == 0.0 and _start_xy(vec, 0) == start
    finally:
        vec.close()


def test_evaluation_schedule_is_scene_major_over_unique_scenes() -> None:
    cfg = UavExploreEnvConfig(scene="tiny, test_A,tiny", spawn="eval")
    assert cfg.scenes == ("tiny", "test_A", "tiny")
    schedule = evaluation_schedule(cfg.scenes)
    assert schedule[:8] == tuple(("tiny", i) for i in range(8))
    assert schedule[8:] == tuple(("test_A", i) for i in range(60))
    assert UavExploreEnvConfig(spawn="train").evaluation_schedule() == ()
    assert UavExploreEnvConfig(spawn=4).gym_kwargs["spawn"] == 4


@pytest.mark.parametrize("name", SETS)
def test_uav_bc_policy_gets_exactly_its_declared_inputs_and_acts(name: str) -> None:
    """env -> preprocess_observation -> env processor -> uav_bc processor -> select_action, as
    in lerobot-eval's rollout, for a policy built from the dataset schema."""
    pytest.importorskip("lerobot_policy_uav", reason="the uav_bc policy plugin is not installed")
    from lerobot_policy_uav.configuration_uav_bc import UAVBCConfig
    from lerobot_policy_uav.modeling_uav_bc import UAVBCPolicy
    from lerobot_policy_uav.observations import dataset_input_features
    from lerobot_policy_uav.processor_uav_bc import make_uav_bc_pre_post_processors

    features = dataset_input_features()
    config = UAVBCConfig(
        observations=name,
        device="cpu",
        input_features={k: v for k, v in features.items() if k.startswith("observation.")},
        output_features={ACTION_KEY: features[ACTION_KEY]},
    )
    policy = UAVBCPolicy(config).eval()  # narrows config.input_features to the set's inputs
    stats = {k: {"mean": torch.zeros(3), "std": torch.ones(3)} for k in config.normalised_keys}
    pre, post = make_uav_bc_pre_post_processors(config, dataset_stats=stats)
    cfg = UavExploreEnvConfig(scene="tiny", observations=name)
    env_pre, env_post = cfg.get_env_processors()
    vec = _vec(cfg)
    try:
        batch = preprocess_observation(_new_rollout(vec))
        batch["task"] = list(vec.call("task_description"))
        batch = env_pre(batch)
        assert {k for k in batch if k.startswith("observation.")} == set(config.input_features)
        with torch.inference_mode():
            action = post(policy.select_action(pre(batch)))
        action = env_post({"action": action})["action"].numpy()
        assert action.shape == (2, 2)
        assert vec.action_space.contains(action.astype(np.float32))
        vec.step(action)
    finally:
        vec.close()
