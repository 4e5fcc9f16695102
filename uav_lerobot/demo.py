"""``uav-demo``: the project's main job on a small built-in default.

For now: a scripted flight (the reactive wanderer) through a catalog scene, with the coverage
printed as it grows and the final top-down view saved as a PNG. Later stages of the pipeline
(recording, BC, SAC, evaluation) join this command as they land.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import draccus
from tqdm import tqdm

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.reactive import ReactiveWanderer


@dataclass
class DemoConfig:
    """Options of ``uav-demo``."""

    scene: str = "train_1"  # catalog scene, gen:<seed>, or a floor-plan YAML
    seconds: float = 120.0  # flight time (sim seconds; 4 policy steps per second)
    controller: str = "ideal"  # ideal | quadrotor
    seed: int = 0
    output_dir: Path = Path("outputs/demo")


def run_demo(cfg: DemoConfig) -> dict[str, float]:
    """Fly the scripted pilot and return the episode summary (coverage, time, collision)."""
    env = ExploreEnv(
        scene=cfg.scene, observations="O4", controller=cfg.controller, render_mode="rgb_array"
    )
    pilot = ReactiveWanderer()
    obs, info = env.reset(seed=cfg.seed)
    steps = int(cfg.seconds / env.clock.policy_dt)
    total_reward = 0.0
    progress = tqdm(range(steps), desc=f"flying {cfg.scene}", unit="step")
    for _ in progress:
        obs, reward, terminated, truncated, info = env.step(pilot.act(env, obs))
        total_reward += reward
        progress.set_postfix(coverage=f"{100 * info['coverage']:.1f}%")
        if terminated or truncated:
            break
    progress.close()
    cfg.output_dir.mkdir(parents=True, exist_ok=True)
    image_path = cfg.output_dir / "flight.png"
    cv2.imwrite(str(image_path), cv2.cvtColor(env.render(), cv2.COLOR_RGB2BGR))
    summary = {
        "coverage": float(info["coverage"]),
        "time_s": float(info["time_s"]),
        "collided": bool(info["collided"]),
        "rooms_entered": int(info["rooms_entered"]),
        "return": total_reward,
    }
    print(
        f"\nscene {cfg.scene}: coverage {100 * summary['coverage']:.1f}% after "
        f"{summary['time_s']:.1f} s, rooms entered {summary['rooms_entered']}, "
        f"collision: {'yes' if summary['collided'] else 'no'}, return {total_reward:.1f}"
    )
    print(f"top-down view of the flight: {image_path}")
    env.close()
    return summary


def main() -> None:
    """Entry point of ``uav-demo``."""
    run_demo(draccus.parse(config_class=DemoConfig))


if __name__ == "__main__":
    main()
