"""The gymnasium env: API conformance, observations, rewards, terminations, determinism."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uav_lerobot  # noqa: F401  (registers the env)
from uav_lerobot.envs import ENV_ID, OBSERVATION_SETS
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.observations import ALL_KEYS, resolve_observation_keys
from uav_lerobot.envs.rewards import RewardWeights
from uav_lerobot.mapping.frontier_guide import FrontierGuide
from uav_lerobot.sim.spec import DroneSpec


@pytest.mark.parametrize("controller", ["ideal", "quadrotor"])
@pytest.mark.parametrize("observations", sorted(OBSERVATION_SETS))
def test_check_env_passes(observations: str, controller: str) -> None:
    env = gym.make(ENV_ID, scene="tiny", observations=observations, controller=controller)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_observation_sets_wire_the_thesis_keys() -> None:
    assert OBSERVATION_SETS["O1"] == ("occupancy", "depth_line")
    assert set(OBSERVATION_SETS["O2"]) == {
        "occupancy",
        "depth_line",
        "linear_velocity",
        "angular_velocity",
    }
    assert set(OBSERVATION_SETS["O3"]) == {"occupancy", "depth_line", "semantic"}
    assert set(OBSERVATION_SETS["O4"]) == {"occupancy", "depth_line", "semantic_line"}
    assert set(OBSERVATION_SETS["O5"]) == set(OBSERVATION_SETS["O3"]) | {
        "linear_velocity",
        "angular_velocity",
    }
    assert set(OBSERVATION_SETS["O6"]) == set(OBSERVATION_SETS["O4"]) | {
        "linear_velocity",
        "angular_velocity",
    }
    assert OBSERVATION_SETS["O7"] == (*OBSERVATION_SETS["O4"], "frontier_guide")
    assert OBSERVATION_SETS["O8"] == (*OBSERVATION_SETS["O6"], "frontier_guide")
    for name, keys in OBSERVATION_SETS.items():
        env = ExploreEnv(scene="tiny", observations=name)
        obs, _ = env.reset(seed=0)
        assert tuple(obs) == keys
        assert env.observation_space.contains(obs)


def test_observation_key_list_and_errors() -> None:
    assert resolve_observation_keys("all") == ALL_KEYS
    assert resolve_observation_keys(["depth", "occupancy"]) == ("depth", "occupancy")
    with pytest.raises(ValueError, match="unknown observation set"):
        resolve_observation_keys("O9")
    with pytest.raises(ValueError, match="unknown observation keys"):
        resolve_observation_keys(["depth", "rgb"])
    with pytest.raises(ValueError, match="controller"):
        ExploreEnv(scene="tiny", controller="rocket")


def test_observation_shapes_and_ranges() -> None:
    env = ExploreEnv(scene="tiny", observations="all")
    obs, info = env.reset(seed=1)
    assert obs["occupancy"].shape == (64, 64) and obs["occupancy"].dtype == np.uint8
    assert obs["depth"].shape == (48, 64) and obs["depth"].dtype == np.float32
    assert obs["semantic"].shape == (48, 64) and obs["semantic"].max() <= 5
    assert (
        obs["depth_line"].shape == (64,)
        and 0 < obs["depth_line"].min() <= obs["depth_line"].max() <= 4.0
    )
    assert obs["semantic_line"].shape == (64,)
    assert obs["linear_velocity"].shape == (3,) and obs["angular_velocity"].shape == (3,)
    # The drone sits at the centre of its egocentric map (class 0 = agent).
    assert obs["occupancy"][31:33, 31:33].tolist() == [[0, 0], [0, 0]]
    for key in ("coverage", "collided", "rooms_entered", "time_s", "is_success", "pose"):
        assert key in info
    assert info["time_s"] == 0.0 and 0 < info["coverage"] < 0.8


def test_flying_forward_matches_the_commanded_speed() -> None:
    env = ExploreEnv(scene="tiny", observations="O2", spawn=(1.5, 2.5, 0.0))
    env.reset(seed=0)
    for _ in range(4):  # 1 s at full forward speed towards +x
        obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0], np.float32))
    assert not terminated
    x, y, _, yaw = info["pose"]
    assert x == pytest.approx(2.5, abs=1e-3) and y == pytest.approx(2.5, abs=1e-3)
    assert obs["linear_velocity"][0] == pytest.approx(1.0, abs=1e-3)
    assert info["time_s"] == pytest.approx(1.0)


def test_collision_terminates_with_the_collision_penalty() -> None:
    # Facing the west wall of the office 0.8 m away.
    env = ExploreEnv(scene="tiny", spawn=(0.8, 2.5, math.pi))
    env.reset(seed=0)
    for _ in range(20):
        _, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0], np.float32))
        if terminated:
            break
    assert terminated and not truncated and info["collided"] and not info["is_success"]
    assert info["reward_collision"] == -100.0
    assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))


def test_the_cylinder_hull_turns_in_place_where_the_box_hits_the_wall() -> None:
    # 0.32 m from the west wall's inner face (x = 0.06): beyond the cylinder's 0.275 m, inside the
    # box's 0.389 m corner radius.
    ended = {}
    for hull in ("box", "cylinder"):
        env = ExploreEnv(scene="tiny", spawn=(0.38, 2.5, 0.0), drone=DroneSpec(hull=hull))
        env.reset(seed=0)
        for _ in range(26):  # a full turn and more at 1 rad/s
            *_, terminated, _, info = env.step(np.array([0.0, 1.0], np.float32))
            if terminated:
                break
        ended[hull] = info["collided"]
    assert ended == {"box": True, "cylinder": False}


def test_idle_penalty_and_new_cells_reward() -> None:
    env = ExploreEnv(scene="tiny", spawn=(2.5, 2.5, 0.0))
    env.reset(seed=0)
    _, reward, *_, info = env.step(np.array([0.0, 0.0], np.float32))
    assert info["reward_idle"] == -0.01
    assert info["new_cells"] == 0 and reward == pytest.approx(-0.01)
    _, reward, *_, info = env.step(np.array([0.0, 1.0], np.float32))  # turning reveals cells
    assert info["reward_idle"] == 0.0 and info["new_cells"] > 0
    assert info["reward_new_cells"] == pytest.approx(0.1 * info["new_cells"])


def test_entering_a_new_room_is_rewarded_once() -> None:
    # Office centre, facing the doorway to the meeting room at (5, 2).
    env = ExploreEnv(scene="tiny", spawn=(3.5, 2.0, 0.0))
    env.reset(seed=0)
    room_rewards = []
    for _ in range(12):  # 3 m east: through the doorway into the meeting room
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], np.float32))
        room_rewards.append(info["reward_new_room"])
        assert not info["collided"]
        if terminated:
            break
    assert room_rewards.count(10.0) == 1
    assert info["rooms_entered"] == 2


def test_success_terminates_at_80_percent_coverage() -> None:
    env = ExploreEnv(scene="tiny", reward_weights=RewardWeights(success_coverage=0.05))
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.array([0.0, 1.0], np.float32))
    assert terminated and info["is_success"] and info["reward_success"] == 150.0


def test_continue_past_goal_pays_the_bonus_once_and_ends_at_the_time_limit() -> None:
    weights = RewardWeights(success_coverage=0.05, continue_past_goal=True)
    env = ExploreEnv(scene="tiny", spawn=(2.5, 2.5, 0.0), reward_weights=weights, time_limit_s=3.0)
    env.reset(seed=0)
    steps = [env.step(np.array([0.0, 1.0], np.float32)) for _ in range(12)]
    assert [s[2] for s in steps] == [False] * 12  # never terminated
    assert [s[3] for s in steps] == [False] * 11 + [True]  # truncated at 3 s
    assert [s[4]["reward_success"] for s in steps] == [150.0] + [0.0] * 11
    assert all(s[4]["is_success"] for s in steps)
    assert steps[-1][4]["coverage"] > steps[0][4]["coverage"]


def test_continue_past_goal_still_terminates_at_a_collision() -> None:
    # Facing the west wall of the office 0.8 m away, 2.4 % covered after the first scan.
    weights = RewardWeights(success_coverage=0.02, continue_past_goal=True)
    env = ExploreEnv(scene="tiny", spawn=(0.8, 2.5, math.pi), reward_weights=weights)
    env.reset(seed=0)
    bonuses = []
    for _ in range(20):
        _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0], np.float32))
        bonuses.append(info["reward_success"])
        if terminated or truncated:
            break
    assert terminated and not truncated and info["collided"] and info["is_success"]
    assert bonuses[0] == 150.0 and bonuses.count(150.0) == 1 and len(bonuses) > 1


def test_truncation_at_the_time_limit() -> None:
    env = ExploreEnv(scene="tiny", spawn=(2.5, 2.5, 0.0), time_limit_s=1.0)
    env.reset(seed=0)
    flags = [env.step(np.array([0.0, 0.3], np.float32))[3] for _ in range(4)]
    assert flags == [False, False, False, True]


def test_registered_time_limit_is_1500_seconds() -> None:
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps * 0.25 == 1500.0


@pytest.mark.parametrize("controller", ["ideal", "quadrotor"])
def test_seeded_runs_reproduce_exactly(controller: str) -> None:
    def rollout() -> list[np.ndarray]:
        env = ExploreEnv(scene="train_1", controller=controller, observations="O6")
        obs, _ = env.reset(seed=123)
        rng = np.random.default_rng(7)
        out = [obs["occupancy"], obs["depth_line"]]
        for _ in range(30):
            obs, _, term, trunc, _ = env.step(rng.uniform([0, -1], [1, 1]).astype(np.float32))
            out += [obs["occupancy"], obs["depth_line"], obs["linear_velocity"]]
            if term or trunc:
                obs, _ = env.reset()
        return out

    a, b = rollout(), rollout()
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_training_spawns_are_random_rooms_and_eval_starts_fixed() -> None:
    env = ExploreEnv(scene="train_1")
    poses = {tuple(np.round(env.reset(seed=s)[1]["pose"], 3)) for s in range(5)}
    assert len(poses) == 5
    env = ExploreEnv(scene="test_A", spawn=7)
    p1 = env.reset(seed=0)[1]["pose"]
    p2 = env.reset(seed=99)[1]["pose"]
    assert np.array_equal(p1, p2)
    p3 = env.reset(options={"spawn": 8})[1]["pose"]
    assert not np.array_equal(p1, p3)


def test_multiple_scenes_are_sampled_per_reset() -> None:
    env = ExploreEnv(scene="train_1,train_2,train_3")
    env.reset(seed=0)
    scenes = {env.reset()[1]["scene"] for _ in range(12)}
    assert scenes == {"train_1", "train_2", "train_3"}


def test_render_is_a_top_down_rgb_frame() -> None:
    env = ExploreEnv(scene="tiny", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    env.step(np.array([0.5, 0.5], np.float32))
    assert env.render().shape == frame.shape
    # The drone is drawn in red.
    assert ((frame[..., 0] > 200) & (frame[..., 1] < 80)).any()


def test_depth_noise_is_off_by_default_and_bounded_when_on() -> None:
    clean = ExploreEnv(scene="tiny", spawn=(2.5, 2.5, 0.0))
    noisy = ExploreEnv(scene="tiny", spawn=(2.5, 2.5, 0.0), depth_noise_std=0.05)
    a, _ = clean.reset(seed=0)
    b, _ = noisy.reset(seed=0)
    diff = b["depth_line"] - a["depth_line"]
    assert np.abs(diff).max() > 0 and 0.02 < diff.std() < 0.08
    assert b["depth_line"].min() >= 0 and b["depth_line"].max() <= 4.0


def test_the_frontier_guide_is_read_off_the_drones_own_grid() -> None:
    env = ExploreEnv(scene="tiny", observations="O7", seed=2)
    obs, info = env.reset(seed=2)
    for _ in range(6):
        x, y, _, yaw = info["pose"]
        guide = FrontierGuide(env.runtime.grid.spec)(env.runtime.grid.states, x, y, yaw)
        np.testing.assert_allclose(obs["frontier_guide"], guide, atol=1e-5)
        assert obs["frontier_guide"][2] < 1.0  # the first scans leave frontiers in reach
        obs, _, _, _, info = env.step(np.array([0.3, 0.5], np.float32))
