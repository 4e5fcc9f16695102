"""Probe: can behaviour cloning fit a scripted pilot's labels on flights it has not seen?

Usage: ``python lab/probe_bc_learnability.py --pilot=smooth [--episodes 20 --updates 3000]
[--unseeded]``.
Flies ``--episodes`` episodes of the pilot on training floors (train_1..3 and gen:1000..,
random training spawns, seeds 0..N-1) with the O4 observations, holds out every fifth flight,
fits the ``uav_bc`` actor network (``lerobot_policy_uav.networks.UAVActor``, its default CNN
encoder) to the others with an L1 loss on its deterministic action (Adam, batch 256, one torch
thread), and prints, on the held-out flights' frames, the forward and yaw L1 of the network
against a constant predictor (the training labels' mean, and their median, the best constant
under L1), with the share of full turns (``|yaw| >= 0.99``) and of stops (forward < 0.05) among
the labels. With ``--fly=gen:301,...`` the fitted actor then flies each scene from start 0
without a shield. docs/smooth_expert.md holds the results.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from lerobot_policy_uav.networks import UAVActor, UAVNetworkSpec
from lerobot_policy_uav.observations import encode_observation

from uav_lerobot.data.record_cli import make_pilot
from uav_lerobot.envs.explore_env import ExploreEnv

KEYS = ("occupancy", "depth_line", "semantic_line")  # what O4 reads
FLOORS = ("train_1", "train_2", "train_3", *(f"gen:{1000 + i}" for i in range(8)))


def parse_args() -> argparse.Namespace:
    """Command-line options."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--pilot", default="smooth", help="a uav-record scripted expert")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--updates", type=int, default=3000)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--eval-every", type=int, default=1000)
    p.add_argument("--time-limit-s", type=float, default=400.0)
    p.add_argument(
        "--fly",
        default="",
        help="comma-separated scenes the fitted actor then flies from start 0 (no shield)",
    )
    p.add_argument(
        "--unseeded",
        action="store_true",
        help="build the pilot without a seed (frontier-based experts: no gain jitter)",
    )
    return p.parse_args()


def fly(
    pilot_name: str, scene: str, seed: int, time_limit_s: float, seeded: bool
) -> dict[str, np.ndarray]:
    """One episode's O4 observations (stacked per key) and actions; the env is reset with
    ``seed``, the pilot seeded with it when ``seeded``."""
    env = ExploreEnv(scene=scene, observations="O4", spawn="train", time_limit_s=time_limit_s)
    obs, _ = env.reset(seed=seed)
    pilot = make_pilot(pilot_name, seed=seed if seeded else None)
    pilot.reset(env)
    frames: dict[str, list[np.ndarray]] = {k: [] for k in (*KEYS, "action")}
    while True:
        action = pilot.act(env, obs)
        for k in KEYS:
            frames[k].append(np.asarray(obs[k]).copy())
        frames["action"].append(action)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    env.close()
    print(
        f"  {scene} seed {seed}: {len(frames['action'])} steps, coverage "
        f"{100 * info['coverage']:.1f} %, collided {info['collided']}",
        flush=True,
    )
    return {k: np.stack(v) for k, v in frames.items()}


def concat(flights: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The flights' frames as one array per key."""
    return {k: np.concatenate([f[k] for f in flights]) for k in flights[0]}


def inputs(data: dict[str, np.ndarray], rows: np.ndarray) -> dict[str, torch.Tensor]:
    """Canonical network inputs of the frames ``rows`` (env encoding -> one-hot tensors)."""
    return encode_observation(
        {f"observation.{k}": data[k][rows] for k in KEYS}, "O4", depth_max_m=4.0
    )


def held_out_l1(actor: UAVActor, data: dict[str, np.ndarray]) -> np.ndarray:
    """Mean absolute error per action dimension of the actor on every frame of ``data``."""
    errors = []
    with torch.no_grad():
        for start in range(0, len(data["action"]), 512):
            rows = np.arange(start, min(start + 512, len(data["action"])))
            pred = actor.deterministic(inputs(data, rows)).numpy()
            errors.append(np.abs(pred - data["action"][rows]))
    return np.concatenate(errors).mean(axis=0)


def fly_actor(actor: UAVActor, scene: str, time_limit_s: float) -> str:
    """One episode of the fitted actor's deterministic action from start 0, as a summary."""
    env = ExploreEnv(scene=scene, observations="O4", spawn=0, time_limit_s=time_limit_s)
    obs, _ = env.reset(seed=0)
    forward = []
    with torch.no_grad():
        while True:
            batch = {f"observation.{k}": np.asarray(obs[k])[None] for k in KEYS}
            action = actor.deterministic(encode_observation(batch, "O4", 4.0))[0].numpy()
            forward.append(float(action[0]))
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    env.close()
    return (
        f"{scene} start 0: {info['time_s']:.0f} s, coverage {100 * info['coverage']:.1f} %, "
        f"collided {info['collided']}, mean forward {np.mean(forward):.3f}"
    )


def main() -> None:
    """Fly, split by flight, fit, report."""
    args = parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    print(f"flying {args.episodes} episodes of {args.pilot}", flush=True)
    flights = [
        fly(args.pilot, FLOORS[i % len(FLOORS)], i, args.time_limit_s, not args.unseeded)
        for i in range(args.episodes)
    ]
    train = concat([f for i, f in enumerate(flights) if i % 5 != 4])
    test = concat([f for i, f in enumerate(flights) if i % 5 == 4])
    labels = train["action"]
    yaw = np.concatenate([f["action"][:, 1] for f in flights])
    fwd = np.concatenate([f["action"][:, 0] for f in flights])
    print(
        f"frames: {len(labels)} train, {len(test['action'])} held out; labels: "
        f"{100 * (np.abs(yaw) >= 0.99).mean():.1f} % full turns, "
        f"{100 * (fwd < 0.05).mean():.1f} % stops, mean forward {fwd.mean():.3f}"
    )
    constants = {"mean": labels.mean(axis=0), "median": np.median(labels, axis=0)}
    baseline = {n: np.abs(test["action"] - c).mean(axis=0) for n, c in constants.items()}
    for name, l1 in baseline.items():
        print(f"constant ({name}) held-out L1: forward {l1[0]:.4f}, yaw {l1[1]:.4f}")

    actor = UAVActor(UAVNetworkSpec(observations="O4"))
    optimiser = torch.optim.Adam(actor.parameters(), lr=args.lr)
    rng = np.random.default_rng(0)
    target = torch.as_tensor(labels)
    t0 = time.process_time()
    for update in range(1, args.updates + 1):
        rows = rng.integers(0, len(labels), args.batch)
        loss = (actor.deterministic(inputs(train, rows)) - target[rows]).abs().mean()
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        if update % args.eval_every == 0 or update == args.updates:
            l1 = held_out_l1(actor, test)
            gain = {n: 1.0 - l1 / b for n, b in baseline.items()}
            print(
                f"update {update}: train L1 {loss.item():.4f}; held-out L1 forward {l1[0]:.4f} "
                f"({100 * gain['mean'][0]:+.1f} % vs mean, {100 * gain['median'][0]:+.1f} % vs "
                f"median), yaw {l1[1]:.4f} ({100 * gain['mean'][1]:+.1f} % vs mean, "
                f"{100 * gain['median'][1]:+.1f} % vs median); "
                f"{time.process_time() - t0:.0f} CPU-s",
                flush=True,
            )

    for scene in filter(None, args.fly.split(",")):
        print("fitted actor:", fly_actor(actor, scene, args.time_limit_s), flush=True)


if __name__ == "__main__":
    main()
