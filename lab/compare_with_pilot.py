"""Where a checkpoint stalls: its actions next to the window-frontier pilot's on its own flight.

Usage::

    python lab/compare_with_pilot.py --policy-path=.../pretrained_model \
        --starts=test_A:33,test_C:39,test_B:52 --steps=800 --block=100

Flies each evaluation start with the checkpoint (the same seed ``uav-eval`` gives it; through
the footprint shield with ``--shield-margin=M``, as ``uav-eval --shield.margin=M``) and asks
the memoryless pilot what it would do in every state the checkpoint visits (DAgger's labels).
Prints, per block of steps, the mean forward and yaw-rate commands of both, the mean |yaw rate|
(a policy that alternates left and right turns has a mean near 0 and a large |yaw rate|) and
how far the drone moved, the coverage at the block's end and, with the shield, the share of
the block's steps whose action it changed.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np
import torch

from uav_lerobot.envs.explore_env import ExploreEnv
from uav_lerobot.evaluation.checkpoint import checkpoint_summary, load_checkpoint_pilot
from uav_lerobot.evaluation.runner import episode_seed
from uav_lerobot.experts.base import Pilot
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.experts.shield_wrapper import shielded
from uav_lerobot.experts.window import WindowFrontierPilot


def parse_args() -> argparse.Namespace:
    """Command-line flags."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--policy-path", required=True, help="a uav_bc / uav_sac pretrained_model/")
    parser.add_argument("--starts", default="test_A:33,test_C:39,test_B:52", help="scene:start,...")
    parser.add_argument("--steps", type=int, default=800, help="policy steps per start at most")
    parser.add_argument("--block", type=int, default=100, help="steps per printed row")
    parser.add_argument("--seed", type=int, default=0, help="uav-eval's --seed")
    parser.add_argument(
        "--shield-margin", type=float, help="fly through the footprint shield with this margin (m)"
    )
    return parser.parse_args()


def compare(
    policy: Pilot,
    keys: Sequence[str],
    scene: str,
    start: int,
    steps: int,
    seed: int,
    shield: ShieldConfig,
) -> np.ndarray:
    """``(steps, 8)``: at each step of the checkpoint pilot ``policy``'s flight from ``start``
    (an env with observation ``keys``), its action (after the footprint ``shield`` when it is
    on), the pilot's label, the drone's (x, y), the coverage (%) after the step and whether the
    shield changed the action (0 or 1)."""
    base = ExploreEnv(scene=scene, observations=list(keys))
    env = shielded(base, shield)
    run_seed = episode_seed(seed, scene, start)
    obs, _ = env.reset(seed=run_seed, options={"scene": scene, "spawn": start})
    torch.manual_seed(run_seed)
    policy.reset(base)
    pilot = WindowFrontierPilot()
    rows = []
    for _ in range(steps):
        wanted, label = policy.act(base, obs), pilot.act(base, obs)
        x, y = base.runtime.world.pose[:2]
        obs, _, terminated, truncated, info = env.step(wanted)
        action = info.get("executed_action", wanted)
        changed = int(info.get("shield_intervened", False))
        rows.append((*action, *label, x, y, 100.0 * info["coverage"], changed))
        if terminated or truncated:
            break
    env.close()
    return np.array(rows, dtype=np.float64)


def main() -> None:
    """Print the comparison for every start."""
    args = parse_args()
    policy = load_checkpoint_pilot(args.policy_path)
    _, keys = checkpoint_summary(args.policy_path)
    shield = ShieldConfig(margin=args.shield_margin)
    for item in args.starts.split(","):
        scene, start = item.rsplit(":", 1)
        rows = compare(policy, keys, scene, int(start), args.steps, args.seed, shield)
        print(f"{scene} start {start}: {len(rows)} steps")
        print(
            "  steps      policy fwd  yaw   |yaw|   pilot fwd  yaw   |yaw|   moved m  "
            "coverage %  shield changed %"
        )
        for k in range(0, len(rows), args.block):
            b = rows[k : k + args.block]
            moved = float(np.hypot(*(b[-1, 4:6] - b[0, 4:6])))
            print(
                f"  {k:5d}-{k + len(b):<5d} {b[:, 0].mean():6.2f} {b[:, 1].mean():+5.2f} "
                f"{np.abs(b[:, 1]).mean():5.2f}   {b[:, 2].mean():6.2f} {b[:, 3].mean():+5.2f} "
                f"{np.abs(b[:, 3]).mean():5.2f}   {moved:6.2f}   {b[-1, 6]:8.1f}   "
                f"{100 * b[:, 7].mean():8.0f}"
            )


if __name__ == "__main__":
    main()
