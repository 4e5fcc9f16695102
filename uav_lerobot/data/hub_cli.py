"""``uav-hub``: push/pull LeRobot datasets to/from a Hugging Face Hub, or serve the loopback Hub.

    uav-hub push --repo-id=USER/NAME [--root=DIR] [--private=true] [--branch=B]
    uav-hub pull --repo-id=USER/NAME [--revision=v3.0] [--root=DIR] [--overwrite=true]
    uav-hub serve --port=P --data=DIR

Flags may also be spelled the draccus way (``--repo_id``). The Hub is ``HF_ENDPOINT``
(default huggingface.co); writes need ``HF_TOKEN`` or ``hf auth login``.
``--root`` defaults to ``$HF_LEROBOT_HOME/<repo_id>`` like LeRobot. A bad flag exits with
status 2; other errors print ``error: <message>`` and exit with status 1.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from uav_lerobot.cli_args import parse_config


@dataclass
class PushConfig:
    """``uav-hub push``: upload a local dataset (LeRobot's push plus a project dataset card)."""

    repo_id: str
    root: Path | None = None
    private: bool = False
    branch: str | None = None
    push_videos: bool = True
    license: str = "apache-2.0"


@dataclass
class PullConfig:
    """``uav-hub pull``: download a dataset revision and check that it loads."""

    repo_id: str
    revision: str = "v3.0"
    root: Path | None = None
    overwrite: bool = False


@dataclass
class ServeConfig:
    """``uav-hub serve``: run the loopback Hub server on 127.0.0.1 until Ctrl-C."""

    data: Path
    port: int = 0


COMMANDS: dict[str, type] = {"push": PushConfig, "pull": PullConfig, "serve": ServeConfig}


def _transfer(cfg: PushConfig | PullConfig) -> None:
    from uav_lerobot.data.hub import pull_dataset, push_dataset

    if isinstance(cfg, PushConfig):
        url = push_dataset(
            cfg.repo_id,
            cfg.root,
            cfg.private,
            branch=cfg.branch,
            push_videos=cfg.push_videos,
            license=cfg.license,
        )
        print(f"pushed {cfg.repo_id} to {url}")
    else:
        root = pull_dataset(cfg.repo_id, cfg.root, cfg.revision, overwrite=cfg.overwrite)
        print(f"pulled {cfg.repo_id}@{cfg.revision} into {root}")


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``uav-hub``; returns the exit status."""
    args = sys.argv[1:] if argv is None else argv
    if not args or args[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if args else 1
    if args[0] not in COMMANDS:
        print(f"error: unknown command {args[0]!r}: use push, pull or serve", file=sys.stderr)
        return 1
    try:
        cfg = parse_config(COMMANDS[args[0]], args[1:], prog=f"uav-hub {args[0]}")
    except SystemExit as done:  # a bad flag (reported) or --help
        return int(done.code or 0)
    if isinstance(cfg, ServeConfig):
        from uav_lerobot.testing.hub import serve

        try:
            serve(cfg.data, cfg.port)
        except (OSError, ValueError) as err:  # a taken port, or none at all
            print(f"error: --port={cfg.port}: cannot serve on 127.0.0.1: {err}", file=sys.stderr)
            return 1
        return 0
    from uav_lerobot.data.hub import HubError  # imports LeRobot: only for push / pull

    try:
        _transfer(cfg)
    except HubError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
