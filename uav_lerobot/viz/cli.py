"""``uav-viz``: look inside an episode with Rerun, from a dataset or a live rollout.

Dataset playback::

    uav-viz --repo-id=local/uav_expert [--root=DIR] --episode=0 [--save=episode.rrd]

Live rollout (``--policy=frontier|window_frontier|random|reactive`` or a checkpoint
``--policy.path=DIR``)::

    uav-viz --policy=reactive --scene=test_B [--start=3] [--seconds=120] [--save=rollout.rrd]

With ``--save`` the recording (with its blueprint) is written headless; without it a native
viewer is spawned when a display is available, else Rerun's web viewer is served on 127.0.0.1
(``--viewer=web`` forces it) and its URL printed.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

from uav_lerobot.cli_args import parse_config
from uav_lerobot.experts.shield import ShieldConfig
from uav_lerobot.viz.blueprint import episode_blueprint
from uav_lerobot.viz.episode import GRID_EVERY, Episode
from uav_lerobot.viz.logger import log_episode
from uav_lerobot.viz.viewer import display_available, save_rrd, serve_web, spawn_viewer

VIEWERS = ("auto", "spawn", "web")


@dataclass
class VizConfig:
    """Options of uav-viz: a dataset episode (--repo_id) or a live rollout (--policy or
    --policy.path), shown in Rerun or saved as an .rrd. Dashes work too (--repo-id)."""

    repo_id: str | None = None  # dataset playback: LeRobotDataset repo id
    root: Path | None = None  # dataset directory; unset: $HF_LEROBOT_HOME/<repo_id>
    episode: int = 0  # dataset episode index
    # Live rollout with a built-in pilot: frontier | window_frontier | random | reactive.
    policy: str | None = None
    policy_path: Path | None = None  # live rollout of a checkpoint dir; also --policy.path=DIR
    # Rollout scene: catalog name, gen:<seed>, or a floor-plan YAML; several, comma-separated:
    # one of them, picked by --seed.
    scene: str = "train_1"
    start: int | None = None  # rollout evaluation start index; unset: random training spawn
    seconds: float = 120.0  # longest rollout in sim seconds (it also stops when the episode ends)
    seed: int = 0  # rollout env and pilot seed
    controller: str = "ideal"  # rollout controller: ideal | quadrotor
    # The footprint shield the rollout flies through (docs/shield.md; off unless --shield.margin).
    shield: ShieldConfig = field(default_factory=ShieldConfig)
    save: Path | None = None  # write this .rrd (with its blueprint) headless instead of viewing
    viewer: str = "auto"  # auto (native if a display, else web) | spawn | web
    web_port: int = 9090  # web viewer HTTP port (127.0.0.1)
    grpc_port: int = 9876  # web viewer gRPC port (127.0.0.1)
    grid_every: int = GRID_EVERY  # log the world grid every N steps (and at the last step)


def normalise_args(argv: list[str]) -> list[str]:
    """Option names with dashes as underscores (``--repo-id``), and LeRobot's
    ``--policy.path=DIR`` / ``--policy.path DIR`` as ``--policy_path=DIR``."""
    out: list[str] = []
    args = iter(argv)
    for arg in args:
        if not arg.startswith("--"):
            out.append(arg)
            continue
        name, eq, value = arg[2:].partition("=")
        name = name.replace("-", "_")
        if name == "policy.path":
            name = "policy_path"
            if not eq:
                eq, value = "=", next(args, "")
        out.append(f"--{name}{eq}{value}")
    return out


def build_episode(cfg: VizConfig) -> Episode:
    """The episode ``cfg`` asks for: a dataset episode or a fresh rollout."""
    live = cfg.policy is not None or cfg.policy_path is not None
    if (cfg.repo_id is not None) == live:
        raise ValueError("give either --repo-id (dataset playback) or --policy / --policy.path")
    if cfg.grid_every < 1:
        raise ValueError(f"--grid_every must be >= 1, got {cfg.grid_every}")
    if cfg.repo_id is not None:
        from uav_lerobot.viz.playback import dataset_episode

        return dataset_episode(cfg.repo_id, cfg.episode, cfg.root, cfg.grid_every)
    from uav_lerobot.viz.rollout import make_pilot, rollout_episode

    pilot = make_pilot(cfg.policy, cfg.policy_path, seed=cfg.seed)
    start = "train" if cfg.start is None else cfg.start
    return rollout_episode(
        pilot, cfg.scene, start, cfg.seconds, cfg.seed, cfg.grid_every, cfg.controller, cfg.shield
    )


def run(cfg: VizConfig) -> Episode:
    """Build the episode and send it to the chosen output; returns the episode."""
    if cfg.viewer not in VIEWERS:
        raise ValueError(f"--viewer must be one of {', '.join(VIEWERS)}, got {cfg.viewer!r}")
    episode = build_episode(cfg)
    blueprint = episode_blueprint()
    log = partial(log_episode, ep=episode)
    print(f"{episode.title}: {episode.num_states} states, coverage {episode.end_coverage:.1%}")
    if cfg.save is not None:
        seconds = save_rrd(cfg.save, log, blueprint, episode.title)
        print(f"logged in {seconds:.2f} s, saved {cfg.save}")
    elif cfg.viewer == "spawn" or (cfg.viewer == "auto" and display_available()):
        seconds = spawn_viewer(log, blueprint, episode.title)
        print(f"logged in {seconds:.2f} s to the viewer")
    else:
        serve_web(log, blueprint, episode.title, cfg.web_port, cfg.grpc_port)
    return episode


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``uav-viz``."""
    args = normalise_args(sys.argv[1:] if argv is None else argv)
    cfg = parse_config(VizConfig, args, prog="uav-viz")
    try:
        run(cfg)
    except (ValueError, RuntimeError, FileNotFoundError) as err:
        raise SystemExit(f"uav-viz: {err}") from err


if __name__ == "__main__":
    main()
