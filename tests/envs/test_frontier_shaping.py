"""The frontier shaping wrapper: the potential-based law, the reward it adds, its errors."""

from __future__ import annotations

import numpy as np
import pytest

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.frontier_shaping import FrontierShapingWrapper
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.experts.shield_wrapper import ShieldWrapper


def _fly(env, seed: int, steps: int) -> tuple[list[float], list[dict], bool]:
    """Random flight from a seeded reset: rewards, infos, and whether it terminated."""
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    rewards, infos = [], []
    for _ in range(steps):
        action = np.array([rng.uniform(0.0, 0.8), rng.uniform(-1.0, 1.0)], np.float32)
        _, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
        infos.append(info)
        if terminated or truncated:
            return rewards, infos, terminated
    return rewards, infos, False


@pytest.mark.parametrize("gamma", [1.0, 0.9])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_discounted_terms_telescope_to_the_potentials_at_the_ends(
    seed: int, gamma: float
) -> None:
    """sum_t gamma^t F_t = gamma^T phi(s_T) - phi(s_0), with phi(terminal) = 0: the law that
    leaves the optimal policies unchanged."""
    weight = 0.7
    env = FrontierShapingWrapper(ExploreEnv(scene="gen:5", observations="O7"), weight, gamma)
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    phi_0 = -weight * env.frontier_distance(obs)
    terms, terminated = [], False
    for _ in range(300):
        action = np.array([rng.uniform(0.0, 0.8), rng.uniform(-1.0, 1.0)], np.float32)
        _, _, terminated, truncated, info = env.step(action)
        terms.append(info["reward_frontier_shaping"])
        if terminated or truncated:
            break
    phi_end = 0.0 if terminated else -weight * info["frontier_distance_m"]
    discounted = sum(gamma**t * f for t, f in enumerate(terms))
    assert discounted == pytest.approx(gamma ** len(terms) * phi_end - phi_0, abs=1e-9)


def test_the_reward_is_the_thesis_reward_plus_the_term() -> None:
    bare, bare_infos, _ = _fly(ExploreEnv(scene="gen:5", observations="O4"), 3, 200)
    env = FrontierShapingWrapper(ExploreEnv(scene="gen:5", observations="O4"), 1.0, 0.99)
    shaped, infos, _ = _fly(env, 3, 200)
    assert len(shaped) == len(bare)
    terms = np.array([i["reward_frontier_shaping"] for i in infos])
    assert np.allclose(np.array(shaped) - np.array(bare), terms, atol=1e-9)
    assert np.abs(terms).max() > 0  # the path to the frontier did change
    assert [i["coverage"] for i in infos] == [i["coverage"] for i in bare_infos]


def test_the_distance_is_the_guides_whether_or_not_the_policy_sees_it() -> None:
    """O7 reads it off the observation, O4 computes it: the same numbers either way."""
    distances = {}
    for observations in ("O4", "O7"):
        env = FrontierShapingWrapper(ExploreEnv(scene="gen:5", observations=observations), 1, 1)
        _, infos, _ = _fly(env, 4, 120)
        distances[observations] = [i["frontier_distance_m"] for i in infos]
    assert distances["O4"] == distances["O7"]
    assert all(0.0 <= d <= 15.0 for d in distances["O4"])


def test_a_collision_ends_with_the_whole_potential_paid_back() -> None:
    """phi(terminal) = 0: the last term is gamma * 0 - phi(s_{T-1}) = weight * L(s_{T-1})."""
    weight = 0.5
    env = FrontierShapingWrapper(ExploreEnv(scene="gen:5", observations="O4"), weight, 0.99)
    obs, _ = env.reset(seed=0)
    distances = [env.frontier_distance(obs)]
    for _ in range(2000):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], np.float32))
        if terminated:
            break
        distances.append(info["frontier_distance_m"])
    assert terminated and info["collided"]
    assert info["reward_frontier_shaping"] == pytest.approx(weight * distances[-1])


def test_the_staged_reset_through_the_shield_starts_where_reset_does() -> None:
    """The batched vector env's spare resets call ``reset_in_stages``, through the shield."""

    def make() -> FrontierShapingWrapper:
        shielded = ShieldWrapper(ExploreEnv(scene="gen:5"), ShieldConfig(margin=0.1))
        return FrontierShapingWrapper(shielded, 1.0, 0.99)

    plain, staged = make(), make()
    obs, _ = plain.reset(seed=6)
    stages = staged.reset_in_stages(seed=6)
    with pytest.raises(StopIteration) as done:
        while True:
            next(stages)
    staged_obs, _ = done.value.value
    assert np.array_equal(staged_obs["occupancy"], obs["occupancy"])
    assert staged.frontier_distance(staged_obs) == plain.frontier_distance(obs)
    action = np.array([0.5, 0.2], np.float32)
    assert plain.step(action)[1] == staged.step(action)[1]


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="shaping weight must be > 0"):
        FrontierShapingWrapper(ExploreEnv(scene="tiny"), 0.0, 0.99)
    with pytest.raises(ValueError, match=r"gamma must be in \(0, 1\]"):
        FrontierShapingWrapper(ExploreEnv(scene="tiny"), 1.0, 1.5)
