"""Probe: does a 2x2-pooled occupancy map (``--policy.map_pool=2``) fit an expert as well as the
full map, and what does each encoder layout cost per update (docs/sac.md)?

Usage: ``python lab/probe_map_pool.py [--updates 1500] [--train-floors 8] [--heldout-floors 3]``.
Flies the frontier expert (``uav_lerobot/experts/frontier.py``) from random training spawns on
generated floors (``gen:1100...`` for fitting, ``gen:1200...`` held out: neither training,
validation nor test floors of the headline), keeps its O4 observations and actions, then fits
the ``uav_bc`` actor (deterministic L1, Adam lr 1e-3, batch 256) for each layout and prints the
forward and yaw L1 on the fitted floors' and the held-out floors' frames, beside a constant
predictor (the fitted frames' median action), and the milliseconds of one forward + backward
at batch 256 (2 threads).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch
from lerobot_policy_uav.networks import UAVActor, UAVNetworkSpec
from lerobot_policy_uav.observations import encode_observation

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.experts.frontier import FrontierExpert

#: Layouts compared: name -> UAVNetworkSpec fields (the rest are uav_bc's defaults).
LAYOUTS: dict[str, dict] = {
    "full map, stem 4, 16-32-64": {"map_pool": 1, "stem_stride": 4, "encoder_dims": (16, 32, 64)},
    "pooled, stem 2, 16-32-64": {"map_pool": 2, "stem_stride": 2, "encoder_dims": (16, 32, 64)},
    "pooled, stem 4, 32-64": {"map_pool": 2, "stem_stride": 4, "encoder_dims": (32, 64)},
    "pooled, stem 4, 16-32-64": {"map_pool": 2, "stem_stride": 4, "encoder_dims": (16, 32, 64)},
}
KEYS = ("occupancy", "depth_line", "semantic_line")


def fly(floors: list[str], episodes_per_floor: int, seed: int, max_steps: int) -> dict:
    """The frontier expert's O4 observations and actions on ``floors``, stacked."""
    env = ExploreEnv(scene=floors[0], observations="O4")
    frames: dict[str, list] = {k: [] for k in (*KEYS, "action")}
    for i, floor in enumerate(floors):
        for e in range(episodes_per_floor):
            obs, _ = env.reset(seed=seed + 100 * i + e, options={"scene": floor})
            pilot = FrontierExpert(seed=seed + e)
            pilot.reset(env)
            for _ in range(max_steps):
                action = pilot.act(env, obs)
                for k in KEYS:
                    frames[k].append(obs[k])
                frames["action"].append(action)
                obs, _, terminated, truncated, _ = env.step(action)
                if terminated or truncated:
                    break
    env.close()
    return {k: np.stack(v) for k, v in frames.items()}


def inputs(frames: dict, rows: np.ndarray, map_pool: int) -> dict[str, torch.Tensor]:
    """Canonical network inputs of ``rows``."""
    batch = {f"observation.{k}": torch.from_numpy(frames[k][rows]) for k in KEYS}
    return encode_observation(batch, "O4", 4.0, map_pool)


def l1(actor: UAVActor, frames: dict, map_pool: int) -> np.ndarray:
    """Mean absolute error (forward, yaw) of the deterministic actions on every frame."""
    errors = []
    with torch.no_grad():
        for start in range(0, len(frames["action"]), 1024):
            rows = np.arange(start, min(start + 1024, len(frames["action"])))
            predicted = actor.deterministic(inputs(frames, rows, map_pool)).numpy()
            errors.append(np.abs(predicted - frames["action"][rows]))
    return np.concatenate(errors).mean(axis=0)


def fit(layout: dict, train: dict, updates: int, seed: int) -> tuple[UAVActor, float]:
    """The actor fitted to ``train``, and the median ms of one forward + backward."""
    torch.manual_seed(seed)
    actor = UAVActor(UAVNetworkSpec(**layout))
    optimiser = torch.optim.Adam(actor.parameters(), lr=1e-3)
    rng = np.random.default_rng(seed)
    times = []
    for _ in range(updates):
        rows = rng.integers(0, len(train["action"]), 256)
        start = time.perf_counter()
        batch = inputs(train, rows, layout["map_pool"])
        loss = (actor.deterministic(batch) - torch.from_numpy(train["action"][rows])).abs()
        optimiser.zero_grad()
        loss.mean().backward()
        optimiser.step()
        times.append(time.perf_counter() - start)
    return actor, 1e3 * statistics.median(times[10:])


def main() -> None:
    """Fly, fit every layout, print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--updates", type=int, default=1500)
    p.add_argument("--train-floors", type=int, default=8)
    p.add_argument("--heldout-floors", type=int, default=3)
    p.add_argument("--episodes", type=int, default=2, help="episodes per floor")
    p.add_argument("--max-steps", type=int, default=1500, help="steps per episode at most")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    torch.set_num_threads(2)
    train_floors = [f"gen:{1100 + i}" for i in range(args.train_floors)]
    heldout_floors = [f"gen:{1200 + i}" for i in range(args.heldout_floors)]
    train = fly(train_floors, args.episodes, args.seed, args.max_steps)
    heldout = fly(heldout_floors, args.episodes, args.seed + 1, args.max_steps)
    print(
        f"frames: {len(train['action'])} fitted ({', '.join(train_floors)}), "
        f"{len(heldout['action'])} held out ({', '.join(heldout_floors)})"
    )
    median = np.median(train["action"], axis=0)
    const_train = np.abs(train["action"] - median).mean(axis=0)
    const_heldout = np.abs(heldout["action"] - median).mean(axis=0)
    print(
        "| layout | ms fwd+bwd | fitted L1 fwd | fitted L1 yaw | held-out L1 fwd | "
        "held-out L1 yaw |"
    )
    print("|---|---|---|---|---|---|")
    print(
        f"| constant (median action) | - | {const_train[0]:.3f} | {const_train[1]:.3f} | "
        f"{const_heldout[0]:.3f} | {const_heldout[1]:.3f} |"
    )
    for name, layout in LAYOUTS.items():
        actor, ms = fit(layout, train, args.updates, args.seed)
        fitted, held = l1(actor, train, layout["map_pool"]), l1(actor, heldout, layout["map_pool"])
        print(
            f"| {name} | {ms:.1f} | {fitted[0]:.3f} | {fitted[1]:.3f} | {held[0]:.3f} | "
            f"{held[1]:.3f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
