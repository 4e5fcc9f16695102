"""The footprint shield: a safety filter on any action, memoryless unless it turns."""

from __future__ import annotations

from dataclasses import replace
from functools import partial

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.envs.vector import BatchedVectorEnv, make_env
from uav_lerobot.evaluation.policies import RandomPilot
from uav_lerobot.experts.following import FootprintGuard
from uav_lerobot.experts.frontier import Sensors, sensors
from uav_lerobot.experts.shield import GUARD_MARGIN, FootprintShield, ShieldConfig
from uav_lerobot.experts.shield_wrapper import ShieldWrapper, shielded
from uav_lerobot.mapping.cells import CellState
from uav_lerobot.mapping.grid import GridSpec
from uav_lerobot.sim.controllers import unicycle_arc
from uav_lerobot.sim.spec import DroneSpec

DEFAULT = ShieldConfig(margin=GUARD_MARGIN)


@pytest.fixture(scope="module")
def env() -> ExploreEnv:
    return ExploreEnv(scene="tiny", observations="O4")


def _fly(env, pilot, seed: int, steps: int) -> tuple[int, int, dict]:
    """Steps flown, shield interventions and the last info of ``pilot`` on ``env``."""
    obs, info = env.reset(seed=seed)
    pilot.reset(env.unwrapped)
    interventions = 0
    for t in range(steps):
        obs, _, terminated, truncated, info = env.step(pilot.act(env.unwrapped, obs))
        interventions += int(info.get("shield_intervened", False))
        if terminated or truncated:
            return t + 1, interventions, info
    return steps, interventions, info


@pytest.mark.parametrize("turn_steps", [0, 12])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_shielded_random_pilot_never_collides_where_the_bare_one_does(
    env, seed, turn_steps
) -> None:
    bare_steps, _, bare = _fly(env, RandomPilot(seed), seed, 150)
    assert bare["collided"] and bare_steps < 150  # the bare random pilot hits a wall

    wrapped = ShieldWrapper(env, replace(DEFAULT, turn_steps=turn_steps))
    steps, interventions, info = _fly(wrapped, RandomPilot(seed), seed, 150)
    assert steps == 150 and not info["collided"]
    assert 0 < interventions <= 150


def test_the_shield_passes_safe_actions_unchanged_at_a_spawn(env) -> None:
    env.reset(seed=3)
    s = sensors(env)
    shield = FootprintShield(DEFAULT)
    for action in ([0.0, 0.0], [0.0, 1.0], [0.0, -0.5]):  # hover, turns in place
        wanted = np.array(action, np.float32)
        assert np.array_equal(shield.filter(s, wanted), wanted)


def test_the_shield_holds_a_move_into_unseen_space_and_has_no_memory(env) -> None:
    env.reset(seed=3)
    s = sensors(env)
    shield = FootprintShield(DEFAULT)
    go = np.array([1.0, 0.0], np.float32)
    seen = shield.filter(s, go)
    # the same pose with nothing mapped: everything beyond the free disk counts as a wall
    blind = shield.filter(replace(s, states=np.full_like(s.states, CellState.UNKNOWN)), go)
    assert blind[0] < go[0]
    assert np.array_equal(shield.filter(s, go), seen)  # the blind step left nothing behind


@pytest.mark.parametrize(("turn_steps", "turn_room"), [(0, None), (12, None), (12, 0.05)])
def test_the_wrapper_flies_what_the_shield_lets_through_and_charges_the_change(
    turn_steps: int, turn_room: float | None
) -> None:
    """``ShieldWrapper`` flies exactly what a :class:`FootprintShield` run by hand on the same
    sensors gives, and its reward is the env's plus ``-penalty x |a - a_shield|_1``."""
    config = ShieldConfig(margin=0.1, turn_steps=turn_steps, turn_room=turn_room)
    by_hand = ExploreEnv(scene="tiny", observations="O4")
    wrapped = ShieldWrapper(ExploreEnv(scene="tiny", observations="O4"), config, penalty=0.5)
    shield = FootprintShield(config)
    pilot = RandomPilot(4)  # seed 4: the escape turns go on for more than one step
    obs, _ = by_hand.reset(seed=4)
    wrapped.reset(seed=4)
    interventions = 0
    for _ in range(120):
        wanted = pilot.act(by_hand, obs)
        executed = shield.filter(sensors(by_hand), wanted)
        obs, reward, terminated, _, info = by_hand.step(executed)
        _, reward_in, terminated_in, _, info_in = wrapped.step(wanted)
        assert np.array_equal(info_in["executed_action"], executed)
        assert np.array_equal(info_in["pose"], info["pose"])
        change = np.abs(wanted - executed).sum()
        assert info_in["reward_shield"] == pytest.approx(-0.5 * change)
        assert reward_in == pytest.approx(reward + info_in["reward_shield"])
        assert info_in["shield_intervened"] == (change > 0) and terminated_in == terminated
        interventions += info_in["shield_intervened"]
        if terminated:
            break
    assert interventions > 0 and not info_in["collided"]


def test_the_wrapper_clips_an_action_to_the_box_before_the_shield(env) -> None:
    wrapped = ShieldWrapper(env, DEFAULT)
    wrapped.reset(seed=3)
    info = wrapped.step(np.array([-0.5, 3.0], np.float32))[4]
    assert tuple(info["executed_action"]) == (0.0, 1.0) and not info["shield_intervened"]


def test_the_shield_is_off_unless_its_margin_is_set(env) -> None:
    assert not ShieldConfig().on and shielded(env, ShieldConfig()) is env
    assert isinstance(shielded(env, DEFAULT), ShieldWrapper)
    with pytest.raises(ValueError, match="needs ShieldConfig.margin"):
        FootprintShield(ShieldConfig())
    with pytest.raises(ValueError, match="give --shield.margin too"):
        ShieldConfig(turn_steps=3)
    with pytest.raises(ValueError, match=r"--shield.margin must be >= 0"):
        ShieldConfig(margin=-0.1)
    with pytest.raises(ValueError, match="penalty must be >= 0"):
        ShieldWrapper(env, DEFAULT, penalty=-1.0)
    assert ShieldConfig(margin=0.1, turn_room=0.0).flags() == [
        "--shield.margin=0.1",
        "--shield.turn_room=0.0",
    ]


def test_check_env_passes_through_the_shield() -> None:
    check_env(
        ShieldWrapper(ExploreEnv(scene="tiny"), ShieldConfig(margin=0.1)), skip_render_check=True
    )


def test_shielded_envs_report_the_executed_actions_through_the_step_table() -> None:
    """Shielded sub-envs of the batched vector env (a worker's too) send ``executed_action`` /
    ``shield_intervened`` / ``reward_shield`` back like any numeric info, equal to what the same
    envs report alone."""
    kwargs = {"scene": "tiny", "observations": "O4", "time_limit_s": 10.0}  # no episode ends
    wrappers = (partial(ShieldWrapper, config=ShieldConfig(margin=0.1), penalty=0.5),)
    num_envs, steps, seed = 2, 12, 3
    actions = np.tile(np.array([1.0, 0.3], np.float32), (steps, num_envs, 1))
    alone = [make_env(kwargs, wrappers) for _ in range(num_envs)]
    for i, env in enumerate(alone):
        env.reset(seed=seed + i)
    venv = BatchedVectorEnv(num_envs, kwargs, num_workers=1, wrappers=wrappers)
    try:
        venv.reset(seed=seed)
        changed = 0
        for t in range(steps):
            _, rewards, terminated, truncated, infos = venv.step(actions[t])
            assert not (terminated | truncated).any()
            for i, env in enumerate(alone):
                _, reward, _, _, info = env.step(actions[t, i])
                assert rewards[i] == reward and infos["reward_shield"][i] == info["reward_shield"]
                np.testing.assert_array_equal(infos["executed_action"][i], info["executed_action"])
                assert infos["shield_intervened"][i] == info["shield_intervened"]
                changed += info["shield_intervened"]
        assert changed > 0  # full speed ahead in tiny's rooms meets a wall within 12 steps
    finally:
        venv.close()


def _facing_a_wall(gap: float = 0.12) -> tuple[Sensors, FootprintGuard]:
    """Sensors of a drone facing a straight wall (+x) with ``gap`` m of conservative clearance,
    on an otherwise free 4 x 4 m map, and the guard of a 0.1 m shield on it."""
    spec = GridSpec((0.0, 0.0), (40, 40), 0.1)
    states = np.full(spec.shape, CellState.FREE, np.uint8)
    states[:, 30] = CellState.OCCUPIED  # cell centres at x = 3.05
    drone = DroneSpec()
    hx, hy, _ = drone.half_size
    x = 3.05 - hx - 0.1 / np.sqrt(2.0) - gap
    none = np.zeros(0)
    s = Sensors(states, spec, (x, 2.0, 0.0), none, none, none, none, drone, 0.25)
    guard = FootprintGuard(spec, (hx, hy), 0.1, 0.25, 1.0, 1.0)
    return s, guard


def _fly_synthetic(shield: FootprintShield, s: Sensors, wanted, steps: int) -> list[tuple]:
    """Apply ``steps`` shield-filtered actions on the static map of ``s``: ``wanted``, or in
    turn each action of a list of them; the poses reached and the executed actions."""
    cycle = wanted if isinstance(wanted, list) else [wanted]
    flown = []
    for k in range(steps):
        action = shield.filter(s, np.array(cycle[k % len(cycle)], np.float32))
        x, y, yaw = s.pose
        pose = unicycle_arc(x, y, yaw, float(action[0]), float(action[1]), s.dt)
        s = replace(s, pose=pose)
        flown.append((pose, (float(action[0]), float(action[1]))))
    return flown


def test_a_pilot_turning_into_a_wall_cycles_through_the_memoryless_shield() -> None:
    """The stall behind most failed BC+SAC episodes (docs/evaluation.md): the pilot asks to
    turn left in front of a wall, the turn would bring a corner within the margin, the escape
    turns right instead, and the pilot's next left turn is allowed back: two poses forever."""
    s, _ = _facing_a_wall()
    flown = _fly_synthetic(FootprintShield(ShieldConfig(margin=0.1)), s, (0.0, 1.0), 30)
    yaws = sorted({round(pose[2], 6) for pose, _ in flown})
    assert yaws == [-0.25, 0.0]
    assert [a for _, a in flown[:2]] == [(0.0, -1.0), (0.0, 1.0)]


def test_turn_steps_keep_the_escape_turning_until_a_straight_move_is_accepted() -> None:
    s, guard = _facing_a_wall()
    shield = FootprintShield(ShieldConfig(margin=0.1, turn_steps=12))
    flown = _fly_synthetic(shield, s, (0.0, 1.0), 12)
    turning = [a for _, a in flown].index((0.0, 1.0))  # the first step the pilot is obeyed
    assert 2 <= turning <= 12 and all(a == (0.0, -1.0) for _, a in flown[:turning])
    faced = flown[turning - 1][0]
    assert faced[2] < -np.pi / 2  # turned away from the wall: a straight move is accepted
    assert guard.filter(s.states, faced, (0.5, 0.0)) == (0.5, 0.0)
    assert guard.filter(s.states, flown[turning - 2][0], (0.5, 0.0)) != (0.5, 0.0)
    points = guard.nearby_obstacles(s.states, *s.pose[:2])
    assert min(guard.clearances(points, [p for p, _ in flown])) >= 0.0


def test_reset_forgets_a_turn_in_progress() -> None:
    s, _ = _facing_a_wall()
    shield = FootprintShield(ShieldConfig(margin=0.1, turn_steps=12))
    wanted = np.array([0.0, 1.0], np.float32)
    assert tuple(shield.filter(s, wanted)) == (0.0, -1.0)  # the escape turn starts
    turned = replace(s, pose=unicycle_arc(*s.pose, 0.0, -1.0, s.dt))
    assert tuple(shield.filter(turned, wanted)) == (0.0, -1.0)  # goes on, against the pilot
    shield.reset()
    assert np.array_equal(
        shield.filter(turned, wanted), FootprintShield(shield.config).filter(turned, wanted)
    )
    with pytest.raises(ValueError, match="turn_steps must be >= 0"):
        FootprintShield(ShieldConfig(turn_steps=-1))


def test_held_turn_gives_a_pilot_pushing_into_a_wall_the_escape() -> None:
    """A pilot that asks for full speed into the wall with a small turn of alternating sign
    (the stall of three failed episodes): the guard strips the forward part and keeps the
    turn, which the memoryless shield does not count as held, so the drone rocks on the spot
    facing the wall; with ``held_turn`` the escape is tried instead."""
    s, _ = _facing_a_wall()
    push = [(0.9, -0.02), (0.9, 0.02)]
    flown = _fly_synthetic(FootprintShield(ShieldConfig(margin=0.1)), s, push, 20)
    assert all(a[0] == 0.0 and abs(a[1]) == pytest.approx(0.02) for _, a in flown)
    assert all(pose[:2] == s.pose[:2] and abs(pose[2]) < 0.01 for pose, _ in flown)
    freed = FootprintShield(ShieldConfig(margin=0.1, held_turn=0.15))
    assert tuple(freed.filter(s, np.array(push[0], np.float32))) == (0.0, -1.0)
    with pytest.raises(ValueError, match="held_turn must be in"):
        FootprintShield(ShieldConfig(held_turn=1.0))


def _beside_a_doorway(y: float) -> tuple[Sensors, FootprintGuard]:
    """Sensors of a drone at ``(1.6, y)`` facing (+x) a wall with a 0.9 m doorway at
    y = 1.6..2.5, on an otherwise free 5 x 4 m map, and the guard of a 0.1 m shield on it."""
    spec = GridSpec((0.0, 0.0), (40, 50), 0.1)
    states = np.full(spec.shape, CellState.FREE, np.uint8)
    states[:, 30] = CellState.OCCUPIED  # cell centres at x = 3.05
    states[16:25, 30] = CellState.FREE  # the doorway: free cells from y = 1.6 to 2.5
    drone = DroneSpec()
    hx, hy, _ = drone.half_size
    none = np.zeros(0)
    s = Sensors(states, spec, (1.6, y, 0.0), none, none, none, none, drone, 0.25)
    return s, FootprintGuard(spec, (hx, hy), 0.1, 0.25, 1.0, 1.0)


def _rooms(guard: FootprintGuard, s: Sensors, flown: list[tuple]) -> np.ndarray:
    points = guard.nearby_obstacles(s.states, *s.pose[:2], window=5.0)
    return guard.turning_rooms(points, np.array([pose[:2] for pose, _ in flown]))


def test_turn_room_keeps_a_pilot_beside_a_doorway_out_of_a_trap() -> None:
    """The trap of most shield-held failures: at test_C start 5 the policy alternates a slow
    left arc and a right turn beside a doorway. Through the plain shield the drone creeps, one
    slowed step at a time, up to the wall beside the jamb, where no turn in place, no straight
    move and no escape is clear, and it stays there for good. With ``turn_room`` it keeps room
    to turn in place all along and can still turn either way."""
    s, guard = _beside_a_doorway(y=1.4)
    s = replace(s, pose=(1.6, 1.4, 0.3))
    alternating = [(0.24, 0.74), (0.05, -0.9)]  # the policy's actions at test_C start 5
    plain = _fly_synthetic(
        FootprintShield(ShieldConfig(margin=0.1, held_turn=0.15)), s, alternating, 100
    )
    end = plain[-1][0]
    assert len({pose for pose, _ in plain[-20:]}) == 1 and _rooms(guard, s, plain).min() < 0.0
    for move in ((0.0, 1.0), (0.0, -1.0), (0.0, 0.5), (0.0, -0.5), (0.5, 0.0)):
        assert guard.filter(s.states, end, move) != move
    assert guard.escape(s.states, end, 4, shorter=True) is None

    config = ShieldConfig(margin=0.1, held_turn=0.15, turn_room=0.1)
    roomy = _fly_synthetic(FootprintShield(config), s, alternating, 100)
    end = roomy[-1][0]
    assert _rooms(guard, s, roomy).min() > 0.0
    assert len({pose for pose, _ in roomy[-20:]}) == 20
    for move in ((0.0, 1.0), (0.0, -1.0)):
        assert guard.filter(s.states, end, move) == move


def test_turn_room_lets_the_drone_fly_straight_through_a_doorway() -> None:
    """A 0.9 m doorway leaves less room to turn than the margin: the straight passage through
    it is allowed all the same."""
    s, guard = _beside_a_doorway(y=2.05)
    flown = _fly_synthetic(FootprintShield(ShieldConfig(0.1, turn_room=0.1)), s, (1.0, 0.0), 12)
    assert flown[-1][0][0] > 3.8 and abs(flown[-1][0][1] - 2.05) < 1e-9
    assert _rooms(guard, s, flown).min() < 0.1  # below the margin inside the doorway


def test_turn_room_slows_a_move_that_would_cramp_the_turning_circle_but_not_a_turn() -> None:
    """A move forward that would end with less room to turn than ``turn_room`` is slowed to keep
    it; a turn in place, which keeps the centre where it is, passes."""
    s, guard = _beside_a_doorway(y=1.0)  # facing the wall 0.6 m below the doorway
    points = guard.nearby_obstacles(s.states, 1.6, 1.0)
    circle = np.hypot(*guard.half_size) + 0.1 / np.sqrt(2.0)  # turning circle + cell radius
    near = replace(s, pose=(3.05 - circle - 0.15, 1.0, 0.0))  # 0.15 m of room to turn
    go, turn = np.array([0.4, 0.0], np.float32), np.array([0.0, 1.0], np.float32)
    assert tuple(FootprintShield(ShieldConfig(margin=0.1)).filter(near, go)) == (0.4, 0.0)
    shield = FootprintShield(ShieldConfig(margin=0.1, turn_room=0.1))
    slowed = tuple(float(v) for v in shield.filter(near, go))
    assert 0.0 < slowed[0] < 0.4 and slowed[1] == 0.0
    end = guard.step_end(near.pose, slowed)
    assert guard.turning_rooms(points, np.array([end[:2]]))[0] >= 0.1 - 1e-6
    assert np.array_equal(shield.filter(near, turn), turn)


def test_turn_room_must_not_be_negative() -> None:
    with pytest.raises(ValueError, match="turn_room must be >= 0"):
        ShieldConfig(margin=0.1, turn_room=-0.01)
