"""The footprint shield: a memoryless safety filter around any pilot."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.evaluation.policies import RandomPilot
from uav_lerobot.experts.frontier import sensors
from uav_lerobot.experts.shield import FootprintShield, ShieldConfig, ShieldedPilot
from uav_lerobot.mapping.cells import CellState


@pytest.fixture(scope="module")
def env() -> ExploreEnv:
    return ExploreEnv(scene="tiny", observations="O4")


def _fly(env: ExploreEnv, pilot, seed: int, steps: int) -> tuple[int, dict]:
    obs, info = env.reset(seed=seed)
    pilot.reset(env)
    for t in range(steps):
        obs, _, terminated, truncated, info = env.step(pilot.act(env, obs))
        if terminated or truncated:
            return t + 1, info
    return steps, info


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_shielded_random_pilot_never_collides_where_the_bare_one_does(env, seed) -> None:
    bare_steps, bare = _fly(env, RandomPilot(seed), seed, 150)
    assert bare["collided"] and bare_steps < 150  # the bare random pilot hits a wall

    pilot = ShieldedPilot(RandomPilot(seed))
    steps, info = _fly(env, pilot, seed, 150)
    assert steps == 150 and not info["collided"]
    assert pilot.kind == "random" and 0 < pilot.interventions <= 150


def test_the_shield_passes_safe_actions_unchanged_at_a_spawn(env) -> None:
    env.reset(seed=3)
    s = sensors(env)
    shield = FootprintShield()
    for action in ([0.0, 0.0], [0.0, 1.0], [0.0, -0.5]):  # hover, turns in place
        wanted = np.array(action, np.float32)
        assert np.array_equal(shield.filter(s, wanted), wanted)


def test_the_shield_holds_a_move_into_unseen_space_and_has_no_memory(env) -> None:
    env.reset(seed=3)
    s = sensors(env)
    shield = FootprintShield()
    go = np.array([1.0, 0.0], np.float32)
    seen = shield.filter(s, go)
    # the same pose with nothing mapped: everything beyond the free disk counts as a wall
    blind = shield.filter(replace(s, states=np.full_like(s.states, CellState.UNKNOWN)), go)
    assert blind[0] < go[0]
    assert np.array_equal(shield.filter(s, go), seen)  # the blind step left nothing behind


def test_the_env_option_flies_exactly_what_a_shielded_pilot_flies() -> None:
    """``ExploreEnv(shield_margin=m)`` filters inside ``step`` what ``ShieldedPilot`` filters
    before it: the same random actions give the same flight, step for step."""
    margin = 0.1
    outside = ExploreEnv(scene="tiny", observations="O4")
    inside = ExploreEnv(scene="tiny", observations="O4", shield_margin=margin)
    pilot = ShieldedPilot(RandomPilot(5), FootprintShield(ShieldConfig(margin=margin)))
    wanted_actions = RandomPilot(5)
    obs, _ = outside.reset(seed=5)
    inside.reset(seed=5)
    pilot.reset(outside)
    wanted_actions.reset(inside)
    interventions = 0
    for _ in range(120):
        executed = pilot.act(outside, obs)
        obs, reward, terminated, _, info = outside.step(executed)
        wanted = wanted_actions.act(inside, obs)
        _, reward_in, terminated_in, _, info_in = inside.step(wanted)
        assert np.array_equal(info_in["executed_action"], executed)
        assert np.array_equal(info_in["pose"], info["pose"])
        assert reward_in == pytest.approx(reward + info_in["reward_shield"])
        change = np.abs(np.clip(wanted, [0, -1], [1, 1]) - executed).sum()
        assert info_in["reward_shield"] == pytest.approx(-0.5 * change)
        assert terminated_in == terminated
        interventions += info_in["shield_intervened"]
        if terminated:
            break
    assert interventions == pilot.interventions > 0
    assert not info_in["collided"]


def test_the_env_option_is_off_by_default_and_refuses_a_negative_margin() -> None:
    env = ExploreEnv(scene="tiny")
    env.reset(seed=0)
    info = env.step(np.array([1.0, 0.0], np.float32))[4]
    assert env.shield is None and "executed_action" not in info and "reward_shield" not in info
    with pytest.raises(ValueError, match="shield_margin must be >= 0"):
        ExploreEnv(scene="tiny", shield_margin=-0.1)
