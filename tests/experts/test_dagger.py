"""DAgger collection: the learner flies, the expert's action is what gets recorded."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uav_lerobot.data.features import decode_frame
from uav_lerobot.data.provenance import episode_provenance
from uav_lerobot.data.recorder import DatasetRecorder, record_episode
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.evaluation.policies import RandomPilot
from uav_lerobot.experts.base import ScriptedPilot
from uav_lerobot.experts.dagger import DAggerPilot
from uav_lerobot.experts.frontier import FrontierExpert


class Constant(ScriptedPilot):
    """Always the same action; counts its resets and calls."""

    def __init__(self, action: tuple[float, float], kind: str = "constant") -> None:
        self.action = np.array(action, np.float32)
        self.kind = kind
        self.resets = self.calls = 0

    def reset(self, env: ExploreEnv) -> None:
        self.resets += 1

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.calls += 1
        return self.action


class Recording(ScriptedPilot):
    """Wraps a pilot and remembers every action it returned."""

    def __init__(self, inner: ScriptedPilot) -> None:
        self.inner, self.kind, self.actions = inner, inner.kind, []

    def reset(self, env: ExploreEnv) -> None:
        self.inner.reset(env)

    def act(self, env: ExploreEnv, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.actions.append(np.asarray(self.inner.act(env, obs), np.float32))
        return self.actions[-1]


@pytest.mark.parametrize("beta", [0.0, 1.0])
def test_beta_picks_who_flies_and_the_label_is_always_the_experts(beta: float) -> None:
    expert, learner = Constant((0.2, -0.5), "frontier"), Constant((0.9, 0.7))
    pilot = DAggerPilot(expert, learner, beta=beta, seed=0)
    env = ExploreEnv(scene="tiny")
    obs, _ = env.reset(seed=0)
    pilot.reset(env)
    for _ in range(5):
        flown = pilot.act(env, obs)
        assert pilot.label.tolist() == expert.action.tolist()
        assert flown.tolist() == (expert if beta == 1.0 else learner).action.tolist()
    assert pilot.learner_steps == (0 if beta == 1.0 else 5)
    assert (expert.calls, learner.calls) == (5, 5)  # the expert plans every step, whoever flies
    assert pilot.kind == "dagger_frontier" and not pilot.realtime


def test_mixing_is_seeded_and_close_to_beta() -> None:
    env = ExploreEnv(scene="tiny")
    obs, _ = env.reset(seed=0)

    def flown(seed: int) -> list[bool]:
        pilot = DAggerPilot(Constant((0.0, 0.0)), Constant((1.0, 0.0)), beta=0.3, seed=seed)
        pilot.reset(env)
        return [bool(pilot.act(env, obs)[0] == 0.0) for _ in range(2000)]

    assert flown(1) == flown(1) and flown(1) != flown(2)
    assert np.mean(flown(1)) == pytest.approx(0.3, abs=0.04)


def test_reset_resets_both_pilots_and_the_count() -> None:
    expert, learner = Constant((0.0, 0.0)), Constant((1.0, 0.0))
    pilot = DAggerPilot(expert, learner, beta=0.0)
    env = ExploreEnv(scene="tiny")
    obs, _ = env.reset(seed=0)
    pilot.reset(env)
    pilot.act(env, obs)
    pilot.reset(env)
    assert (expert.resets, learner.resets, pilot.learner_steps, pilot.label) == (2, 2, 0, None)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match=r"beta must be in \[0, 1\]"):
        DAggerPilot(Constant((0, 0)), Constant((0, 0)), beta=1.5)
    human = Constant((0, 0))
    human.realtime = True
    with pytest.raises(ValueError, match="scripted expert"):
        DAggerPilot(human, Constant((0, 0)), beta=0.0)


def test_recorded_actions_are_the_expert_labels_of_the_learners_flight(tmp_path: Path) -> None:
    env = ExploreEnv(scene="tiny", observations="all", time_limit_s=10.0)
    expert = Recording(FrontierExpert(seed=0))
    learner = Recording(RandomPilot(seed=0))
    pilot = DAggerPilot(expert, learner, beta=0.0, seed=0)
    with DatasetRecorder("local/dagger", tmp_path / "ds") as rec:
        outcome = record_episode(env, pilot, rec, seed=3, provenance={"expert": "frontier"})
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/dagger", root=tmp_path / "ds")
    recorded = np.stack([decode_frame(ds[i])["action"] for i in range(len(ds))])
    assert len(ds) == outcome.steps == len(expert.actions) == len(learner.actions)
    np.testing.assert_array_equal(recorded, np.stack(expert.actions))
    assert not np.allclose(recorded, np.stack(learner.actions))
    # The flight was the learner's: replaying its actions gives the recorded poses.
    replay = ExploreEnv(scene="tiny", observations="all", time_limit_s=10.0)
    _, info = replay.reset(seed=3)
    poses = [info["pose"]]
    for a in learner.actions[:-1]:
        poses.append(replay.step(a)[4]["pose"])
    np.testing.assert_allclose(
        np.stack([decode_frame(ds[i])["pose"] for i in range(len(ds))]), poses, atol=1e-4
    )
    (prov,) = episode_provenance(tmp_path / "ds")
    assert prov["pilot"] == "dagger_frontier" and prov["learner_steps"] == outcome.steps
