"""Human teleop recorded end to end: keyboard events drive the recorder into a LeRobotDataset."""

from __future__ import annotations

import os

os.environ["SDL_VIDEODRIVER"] = "dummy"
os.environ["SDL_AUDIODRIVER"] = "dummy"

# ruff: noqa: E402 - pygame must see the SDL settings above
import numpy as np
import pygame
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from uav_lerobot.data.features import decode_frame
from uav_lerobot.data.provenance import episode_provenance
from uav_lerobot.data.recorder import DatasetRecorder, record_episode
from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.teleop import KeyboardPilot


class ScriptedKeys:
    """Wraps a keyboard pilot and presses keys at given steps, like a person at the keyboard."""

    def __init__(self, pilot: KeyboardPilot, presses: dict[int, list[tuple[int, bool]]]) -> None:
        self.pilot = pilot
        self.presses = presses
        self.kind = pilot.kind
        self.realtime = pilot.realtime
        self.step = 0

    def wait_for_start(self) -> bool:
        pygame.event.post(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_SPACE))
        return self.pilot.wait_for_start()

    def reset(self, env: ExploreEnv) -> None:
        self.pilot.reset(env)

    def act(self, env: ExploreEnv, obs: dict) -> np.ndarray:
        for key, down in self.presses.get(self.step, []):
            kind = pygame.KEYDOWN if down else pygame.KEYUP
            pygame.event.post(pygame.event.Event(kind, key=key))
        self.step += 1
        return self.pilot.act(env, obs)

    def control(self):
        return self.pilot.control()

    def close(self) -> None:
        self.pilot.close()


def test_keyboard_teleop_records_a_dataset(tmp_path) -> None:
    # Hold W from the start, turn left (A) for steps 3-5, then save with Enter at step 8.
    presses = {
        0: [(pygame.K_w, True)],
        3: [(pygame.K_a, True)],
        6: [(pygame.K_a, False)],
        8: [(pygame.K_RETURN, True)],
    }
    pilot = ScriptedKeys(KeyboardPilot(window_scale=2, poll_interval_s=0.001), presses)
    env = ExploreEnv(scene="tiny", observations="all", spawn=(2.5, 2.0, 0.0))
    root = tmp_path / "teleop"
    try:
        assert pilot.wait_for_start()
        with DatasetRecorder("local/teleop", root=root) as recorder:
            outcome = record_episode(
                env, pilot, recorder, seed=0, provenance={"expert": pilot.kind}, progress=False
            )
    finally:
        pilot.close()
    assert outcome is not None

    ds = LeRobotDataset("local/teleop", root=root)
    assert ds.meta.total_episodes == 1
    frames = [decode_frame(ds[i], depth_unit=ds.depth_output_unit) for i in range(len(ds))]
    actions = np.stack([f["action"] for f in frames])
    assert len(frames) == 9  # saved on the step Enter was pressed
    assert (actions[:, 0] > 0).all()  # W held throughout
    assert (actions[3:6, 1] > 0).any() and actions[0, 1] == 0  # A turns left, only when held
    assert episode_provenance(root)[0]["expert"] == "keyboard"
